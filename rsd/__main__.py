"""``python -m rsd``: the ``rsd`` command line (the same as the installed ``rsd`` script)."""

import sys

from rsd.cli import main

if __name__ == "__main__":
    sys.exit(main())
