"""``python -m ssme_detect.cli``."""

import sys

from . import main

sys.exit(main())
