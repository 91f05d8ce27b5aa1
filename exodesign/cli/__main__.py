"""``python -m exodesign.cli``."""

import sys

from . import main

sys.exit(main())
