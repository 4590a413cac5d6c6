"""``python -m sim_vehicle`` = ``sim-vehicle``."""

import sys

from .cli import main

sys.exit(main())
