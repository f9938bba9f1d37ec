"""The everyday grammar: the open grammar with sequencing and until made common, and words that
only the test split says.

``WEIGHTS`` multiplies the sampling weight of the productions that derive ``Sequence`` (``then``,
``after that``, ``before`` => ``F (a & F b)``), ``Until`` (``until``, ``till`` => ``a U b``) and,
with the negation switch, ``Avoid`` and ``Avoiding`` (``never``, ``stay away from``, ``without``
=> ``G ! a``), so that about one command in ten uses each (the open grammar: one in a hundred);
``NEGATION_CLASS_WEIGHTS`` draws obligations, the class of ``Y without X-ing``, more often then.

``HELD_OUT`` maps a word that training keeps to the synonyms only test sentences use: GloVe
words outside the open grammar (*maple*, *clasp*, *someday*) and a few of its own synonyms
(*cottage*, *pennant*, *clementine*, *perpetually*), which training sentences get replaced by
their kept word. Each maps to one kept word; both name the same object or operator in every
production that uses them, so a substitution never changes the formula.
"""

from ltl_torchrl.ltl import PAPER_CLASS_COUNTS

from .open import FRESH, PHRASAL, RULES

__all__ = ["FRESH", "HELD_OUT", "NEGATION_CLASS_WEIGHTS", "PHRASAL", "RULES", "WEIGHTS"]

WEIGHTS = {"Sequence": 10.0, "Until": 5.0, "Avoid": 10.0, "Avoiding": 10.0}
# with the negation switch obligations (where "Y without X-ing" lives) are drawn 4x as often
NEGATION_CLASS_WEIGHTS = {**PAPER_CLASS_COUNTS, "obligation": 4 * PAPER_CLASS_COUNTS["obligation"]}

HELD_OUT: dict[str, tuple[str, ...]] = {
    # objects and their adjectives
    "house": ("cottage", "bungalow"),
    "tree": ("maple", "birch", "elm"),
    "flag": ("pennant", "ensign"),
    "tangerine": ("clementine",),
    "red": ("crimson", "scarlet"),
    "big": ("huge", "large"),
    "little": ("small", "tiny"),
    "old": ("ancient",),
    # verbs
    "possess": ("own",),
    "grasp": ("clasp", "grip", "clutch"),
    "grab": ("snatch",),
    "fetch": ("bring",),
    "walk": ("hike",),
    # temporal words
    "eventually": ("someday", "sometime"),
    "always": ("perpetually", "eternally"),
    "repeatedly": ("frequently", "habitually"),
}
