"""autopilot/mavlink."""
