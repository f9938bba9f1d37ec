"""Models: the compositional recurrent planner (docs/spec.md §4) and the parser (§5)."""

from ltl_torchrl.models.decoder import AttnDecoder
from ltl_torchrl.models.encoder import Encoded, Encoder
from ltl_torchrl.models.parser import Parser, ParserConfig, load_parser
from ltl_torchrl.models.parser_actor import FormulaDistribution, make_parser_actor
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_api import as_planner_net, planner_formulas, rollout, score
from ltl_torchrl.models.planner_arch import (
    EMBED_KEY,
    HIDDEN_KEY,
    OUT_KEY,
    PlannerConfig,
    flatten_observation,
)
from ltl_torchrl.models.planner_checkpoint import load_planner, save_planner
from ltl_torchrl.models.planner_modules import (
    PlannerActorCritic,
    PlannerTrunk,
    make_planner_actor_critic,
)
from ltl_torchrl.models.reward import PlannerScorer
from ltl_torchrl.models.vocab import WordVocab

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
    # parser
    "AttnDecoder",
    "Encoded",
    "Encoder",
    "FormulaDistribution",
    "Parser",
    "ParserConfig",
    "PlannerScorer",
    "WordVocab",
    "load_parser",
    "make_parser_actor",
]
