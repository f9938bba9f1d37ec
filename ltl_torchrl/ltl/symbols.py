"""Names, orders and operator tables shared by every layer (the single source of docs/design.md)."""

from __future__ import annotations

from dataclasses import dataclass

ITEMS = ("apple", "orange", "pear")
LANDMARKS = ("flag", "house", "tree")
BASE_ATOMS = ITEMS + LANDMARKS
CLOSER = tuple(f"closer_{a}" for a in BASE_ATOMS)
PROPOSITIONS = BASE_ATOMS + CLOSER  # the env's `propositions [N, 12]` column order

OBJECT_IDS = {name: 1 + i for i, name in enumerate(BASE_ATOMS)}  # grid ids; 0 is empty
ACTIONS = ("down", "up", "left", "right", "use")
FACINGS = ("down", "up", "left", "right")  # move action i < 4 sets facing i

TRUE_TOKEN, FALSE_TOKEN = "true", "false"
CONSTANTS = (TRUE_TOKEN, FALSE_TOKEN)  # produced by progression, never in model vocabularies

UNARY = ("G", "F", "X", "!")
BINARY = ("U", "&", "|")
TEMPORAL = frozenset({"G", "F", "X", "U"})
ARITY = {**{op: 1 for op in UNARY}, **{op: 2 for op in BINARY}}

# Binding strength, tighter first: unary > U > & > |.  U is right-assoc, & and | left-assoc.
UNARY_PRECEDENCE = 4
PRECEDENCE = {"U": 3, "&": 2, "|": 1}
RIGHT_ASSOC = frozenset({"U"})

PRETTY = {"G": "□", "F": "◇", "X": "○", "!": "¬", "U": "U", "&": "∧", "|": "∨"}


@dataclass(frozen=True)
class Formalism:
    """Which optional operators (``!`` negation, ``X`` strong next) a formula may use.

    The default, ``Formalism()``, is the paper's: ``G F U & |`` only.
    """

    negation: bool = False
    next: bool = False

    @property
    def unary(self) -> tuple[str, ...]:
        """Enabled unary operators, in a fixed order (``G F`` then ``X`` then ``!``)."""
        return ("G", "F") + (("X",) if self.next else ()) + (("!",) if self.negation else ())

    @property
    def binary(self) -> tuple[str, ...]:
        """Enabled binary operators (always ``U & |``)."""
        return BINARY

    @property
    def operators(self) -> tuple[str, ...]:
        return self.unary + self.binary

    def allows(self, op: str) -> bool:
        """Whether operator token ``op`` is enabled (atoms and constants are not operators)."""
        if op == "!":
            return self.negation
        if op == "X":
            return self.next
        return op in ARITY


PAPER = Formalism()
FULL = Formalism(negation=True, next=True)
