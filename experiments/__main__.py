"""``python -m experiments``: the ``steer-env`` command line."""

import sys

from experiments.cli import main

sys.exit(main())
