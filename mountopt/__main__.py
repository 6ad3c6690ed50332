"""`python -m mountopt`: the same command line as the `mountopt` script."""

import sys

from mountopt.cli import main

sys.exit(main())
