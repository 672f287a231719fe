"""``python -m autopilot`` is ``trirotor-sitl``."""

import sys

from autopilot.cli import main

sys.exit(main())
