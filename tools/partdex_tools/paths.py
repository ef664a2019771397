"""Where the tools find the repository's files.

The package is installed editable from the checkout (``pip install -e tools``, done by
``tools/setup.sh``), so the repository root is found from this file: the generators read and write
``weights/``, ``tests/fixtures/`` and ``tools/descriptions/`` of the checkout they belong to.
"""

from pathlib import Path

TOOLS = Path(__file__).resolve().parent.parent  # tools/
ROOT = TOOLS.parent  # the repository root
