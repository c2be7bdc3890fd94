"""``python -m sma_laguerre_control.nodes.plant``: the plant node, as ``ros2 run`` starts it."""

import sys

from .node import main

sys.exit(main())
