"""TorchRL loss modules: A2C and imitation of the oracle for the planner (docs/spec.md §4),
supervised losses for the parser (§5)."""

from ltl_torchrl.losses.a2c import LOSS_KEYS, A2CConfig, PlannerA2C
from ltl_torchrl.losses.imitation import PlannerImitation
from ltl_torchrl.losses.supervised import GeneratorLoss, SupervisedLoss

__all__ = ["LOSS_KEYS", "A2CConfig", "GeneratorLoss", "PlannerA2C", "PlannerImitation",
           "SupervisedLoss"]
