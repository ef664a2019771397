#!/usr/bin/env python3
"""Entry script of ``partdex_tools.simulate`` (the tool's docstring and ``--help`` say what it does)."""

import sys

from partdex_tools.simulate import main

if __name__ == "__main__":
    sys.exit(main())
