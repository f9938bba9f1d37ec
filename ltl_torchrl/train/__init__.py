"""The training library: what the stages of ``python -m ltl_torchrl.trainer`` run.

:mod:`.planner` pretrains the compositional planner (imitation, DAgger, A2C/PPO) and
:mod:`.parser` trains the semantic parser (one module per ``method``: supervised, seq2seq,
weak); they share :mod:`.common` (config validation, run directories, seeding),
:mod:`.checkpoint`, :mod:`.loggers`, :mod:`.progress` and the parser's epoch loop,
:mod:`.loop` (fit, optimizer step, minibatch epoch). The command line itself is
:mod:`ltl_torchrl.cli`.
"""
