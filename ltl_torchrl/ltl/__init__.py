"""LTL_f core: formulas, parsing, semantics, progression, DFAs, equivalence, tokens, sampling,
simplification.

Pure Python (numpy only for the decoding-mask and DFA tables); every later layer builds on it.

>>> from ltl_torchrl.ltl import parse, ground, accepts, equivalent
>>> f = parse("G (apple | tree) & F flag")
>>> f.rpn()
['apple', 'tree', '|', 'G', 'flag', 'F', '&']
>>> accepts(ground(f), [{"tree", "closer_flag"}, {"tree", "flag"}])
True
>>> equivalent(parse("F (closer_apple U apple)"), parse("F apple"))
True
"""

from .automaton import DFA, accepts_cached, dfa_for
from .edits import neighbours
from .equivalence import (
    MAX_PRODUCT_TRANSITIONS,
    EquivalenceLimitError,
    canonical,
    distinguishing_trace,
    equivalent,
    first_acceptance_equivalent,
)
from .formula import FALSE, TRUE, And, Atom, F, Formula, G, Not, Or, U, X, conj, disj
from .parser import MAX_FORMULA_SIZE, LTLSyntaxError, from_rpn, parse
from .progression import normalize, progress
from .sampling import (
    CLASSES,
    CONSTRUCTIONS,
    PAPER_CLASS_COUNTS,
    construction,
    guarantee,
    obligation,
    persistence,
    reactivity,
    recurrence,
    safety,
    sample_construction,
    sample_formula,
    sample_general,
    sample_mixed,
    sample_prop,
    syntactic_class,
)
from .semantics import accepts, final, ground
from .simplify import simplify
from .symbols import (
    ACTIONS,
    ARITY,
    BASE_ATOMS,
    BINARY,
    CLOSER,
    FACINGS,
    FULL,
    ITEMS,
    LANDMARKS,
    OBJECT_IDS,
    PAPER,
    PRECEDENCE,
    PROPOSITIONS,
    UNARY,
    Formalism,
)
from .tokens import BOS, EOS, PAD, Vocabulary

__all__ = [
    "ACTIONS", "ARITY", "BASE_ATOMS", "BINARY", "BOS", "CLASSES", "CLOSER", "CONSTRUCTIONS",
    "DFA", "EOS",
    "FACINGS", "FALSE", "FULL", "ITEMS", "LANDMARKS", "MAX_FORMULA_SIZE",
    "MAX_PRODUCT_TRANSITIONS", "OBJECT_IDS", "PAD", "PAPER", "PAPER_CLASS_COUNTS", "PRECEDENCE",
    "PROPOSITIONS", "TRUE", "UNARY", "And", "Atom", "EquivalenceLimitError", "F",
    "Formalism", "Formula", "G", "LTLSyntaxError", "Not", "Or", "U", "Vocabulary", "X",
    "accepts", "accepts_cached", "canonical", "conj", "construction", "dfa_for", "disj",
    "distinguishing_trace",
    "equivalent", "final", "first_acceptance_equivalent", "from_rpn", "ground", "guarantee",
    "neighbours", "normalize", "obligation",
    "parse", "persistence", "progress", "reactivity", "recurrence", "safety",
    "sample_construction", "sample_formula", "sample_general", "sample_mixed", "sample_prop",
    "simplify", "syntactic_class",
]
