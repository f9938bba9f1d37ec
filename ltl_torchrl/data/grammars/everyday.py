"""The everyday grammar: the open grammar with sequencing and until made common, and words that
only the test split says.

``WEIGHTS`` multiplies the sampling weight of the productions that derive ``Sequence`` (``then``,
``after that``, ``before`` => ``F (a & F b)``) and ``Until`` (``until``, ``till`` => ``a U b``),
so that about one command in ten uses them (the open grammar: one in a hundred).

``HELD_OUT`` maps a word that training keeps to the synonyms only test sentences use: GloVe
words outside the open grammar (*maple*, *clasp*, *someday*) and a few of its own synonyms
(*cottage*, *pennant*, *clementine*, *perpetually*), which training sentences get replaced by
their kept word. Each maps to one kept word; both name the same object or operator in every
production that uses them, so a substitution never changes the formula.
"""

from .open import FRESH, PHRASAL, RULES

__all__ = ["FRESH", "HELD_OUT", "PHRASAL", "RULES", "WEIGHTS"]

WEIGHTS = {"Sequence": 10.0, "Until": 5.0}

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
