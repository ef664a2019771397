"""partdex's Python tools: generators of the shipped assets and test fixtures, the exporter, the
synthetic dataset and its training loop, the PyTorch baselines.

One module per tool, each with a ``main(argv=None)``; ``tools/<name>.py`` and the ``partdex-*``
console scripts call it, and ``python -m partdex_tools.<name>`` runs it too. The PyTorch reference
they build on is the sibling package ``partdex_ref``. Both are installed editable by
``tools/setup.sh`` (``pip install -e tools``).
"""
