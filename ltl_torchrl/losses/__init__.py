"""TorchRL loss modules for the parser (SPEC §5)."""

from ltl_torchrl.losses.supervised import GeneratorLoss, SupervisedLoss

__all__ = ["GeneratorLoss", "SupervisedLoss"]
