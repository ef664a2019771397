#!/usr/bin/env python3
"""Entry script of ``partdex_tools.train`` (``partdex_tools.train.cli``'s docstring and ``--help``
say what it does)."""

import sys

from partdex_tools.train.cli import main

if __name__ == "__main__":
    sys.exit(main())
