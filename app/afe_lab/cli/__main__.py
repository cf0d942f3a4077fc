"""``python -m afe_lab.cli``: the command line."""

import sys

from . import main

sys.exit(main())
