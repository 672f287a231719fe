"""autopilot: the emulated flight controller (runtime, control, MAVLink, paper reproduction)."""
