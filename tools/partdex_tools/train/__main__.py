"""``python -m partdex_tools.train``: the same as ``tools/train.py``."""

from .cli import main

raise SystemExit(main())
