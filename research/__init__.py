"""Research tools built on the flight controller and the simulator: the paper reproduction
(``trirotor-paper``) and Monte-Carlo robustness campaigns (``trirotor-sweep``).

This package sits above ``autopilot`` and ``simulator``: it may import both; neither imports it.
Editing a figure or a metric here never recompiles the flight controller's kernels.
"""
