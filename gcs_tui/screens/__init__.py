"""Screens of the ground station: dashboard, internals, parameters, mission, offboard."""
