"""``python -m loom_avoid_ros.bag <command>``: see :mod:`loom_avoid_ros.bag.commands`."""

import sys

from loom_avoid_ros.bag.commands import main

sys.exit(main())
