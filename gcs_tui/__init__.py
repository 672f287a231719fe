"""trirotor-gcs: a terminal ground station that is an ordinary MAVLink client.

It imports nothing from ``autopilot`` or ``simulator``: it talks MAVLink 2 (pymavlink) to any
vehicle, our emulator, PX4 SITL or ArduPilot SITL alike.
"""

import os

# pymavlink chooses its dialect when mavutil is first imported; ask for MAVLink 2 framing before
# any module of this package imports it.
os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "all")  # gcs_tui.mav: common + ArduPilot + development
