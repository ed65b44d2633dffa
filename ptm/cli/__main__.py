"""`python -m ptm.cli`: the `ptm` command."""

import sys

from ptm.cli import main

if __name__ == "__main__":
    sys.exit(main())
