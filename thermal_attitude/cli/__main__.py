"""``python -m thermal_attitude.cli``: the same as the ``thermal-attitude`` console script."""

import sys

from . import main

sys.exit(main())
