"""autopilot/control."""
