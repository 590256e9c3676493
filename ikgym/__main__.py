"""``python -m ikgym``: the ``ikgym`` command line."""

import sys

from ikgym.benchmarks.cli import main

if __name__ == "__main__":
    sys.exit(main())
