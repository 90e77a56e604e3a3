"""``python -m ssme_detect.cli``."""

import sys

from ssme_detect.cli import main

sys.exit(main())
