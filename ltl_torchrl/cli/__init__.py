"""The command lines, one per verb, on top of every library layer.

:mod:`~ltl_torchrl.cli.app` is the Hydra app (``python -m ltl_torchrl.trainer``, ``ltl-train``:
the training stages of :mod:`~ltl_torchrl.cli.stages` and the :mod:`~ltl_torchrl.cli.pipeline`);
:mod:`~ltl_torchrl.cli.data` generates, describes and checks datasets (``python -m
ltl_torchrl.data``, ``ltl-data``); :mod:`~ltl_torchrl.cli.eval` evaluates (``python -m
ltl_torchrl.eval``, ``ltl-eval``); :mod:`~ltl_torchrl.cli.parse` parses and executes commands
(``python -m ltl_torchrl.parse``, ``ltl-parse``). The ``__main__`` modules of the packages
below only call these ``main`` functions.
"""
