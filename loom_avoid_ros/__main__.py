"""``python -m loom_avoid_ros <command>``: see :mod:`loom_avoid_ros.cli`."""

import sys

from loom_avoid_ros.cli import main

sys.exit(main())
