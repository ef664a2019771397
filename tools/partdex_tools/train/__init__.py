"""``tools/train.py``: training of the compact model on the synthetic dataset.

``data`` (prepared clouds, descriptions, ground-truth filter, batches), ``step`` (the model side of
a step: cached-index encoders, loss, frozen encoders, EMA, optimiser, start-up check), ``run`` (the
run's state, checkpoint and loop), ``curve`` (the training-curve PNG) and ``cli`` (the command
line, ``main``; its docstring is the recipe).
"""
