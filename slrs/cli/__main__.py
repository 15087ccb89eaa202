"""`python -m slrs.cli`: the `slrs` command."""

import sys

from slrs.cli import main

sys.exit(main())
