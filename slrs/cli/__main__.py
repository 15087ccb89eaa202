"""`python -m slrs.cli`: the `slrs` command."""

import sys

from slrs.cli import main

if __name__ == "__main__":
    sys.exit(main())
