#!/usr/bin/env python3
"""Entry script of ``partdex_tools.make_partial_split`` (the tool's docstring and ``--help`` say what it does)."""

import sys

from partdex_tools.make_partial_split import main

if __name__ == "__main__":
    sys.exit(main())
