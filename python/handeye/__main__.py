"""`python -m handeye` runs the `handeye` command."""

import sys

from .cli import main

sys.exit(main())
