"""Navigation: the AUTO modes and POSCTL.

- ``navigator``: :class:`~autopilot.navigation.navigator.Navigator`, the pure planner (mission
  items, takeoff, RTL, land, POSCTL sticks -> a guidance target);
- ``vehicle_navigator``: :class:`~autopilot.navigation.vehicle_navigator.VehicleNavigator`,
  navigator + guidance + failsafe monitor behind the vehicle's seam;
- ``seam``: what the vehicle sees of it (:class:`~autopilot.navigation.seam.NavigatorSeam`);
- ``mission_items``: mission items, their validation and the store the mission protocol fills;
- ``params``: the navigator's parameters (light to import: registered before anything heavy).
"""
