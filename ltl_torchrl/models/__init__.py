"""Models: the compositional recurrent planner (SPEC §4) and, later, the parser (SPEC §5)."""

from ltl_torchrl.models.planner import (
    EMBED_KEY,
    HIDDEN_KEY,
    OUT_KEY,
    CompositionalPlanner,
    PlannerActorCritic,
    PlannerConfig,
    PlannerTrunk,
    flatten_observation,
    load_planner,
    make_planner_actor_critic,
    save_planner,
)
from ltl_torchrl.models.planner_api import as_planner_net, planner_formulas, rollout, score

__all__ = [
    "EMBED_KEY",
    "HIDDEN_KEY",
    "OUT_KEY",
    "CompositionalPlanner",
    "PlannerActorCritic",
    "PlannerConfig",
    "PlannerTrunk",
    "as_planner_net",
    "flatten_observation",
    "load_planner",
    "make_planner_actor_critic",
    "planner_formulas",
    "rollout",
    "save_planner",
    "score",
]
