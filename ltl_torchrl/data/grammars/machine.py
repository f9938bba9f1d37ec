"""The machine grammar: Appendix A of Wang et al. (2020), every production and terminal as printed.

Each production is paired with its formula construction.  Prefixes and suffixes carry their
temporal operator (``always => G``), ``BinOp`` its connective, ``UOp`` the negation (only with
the negation switch).  Commas are written as separate words.  The paper typesets the third
item predicate as ``hold the Item`` (plain-font Item); it is the ``Item`` nonterminal, as in
the released generator.
"""

RULES = r"""
BinOp        -> and => &
              | or => |
UOp          -> do not / you should not => !
Item         -> apple => apple
              | orange => orange
              | pear => pear
Landmark     -> flag => flag
              | house => house
              | tree => tree
Predicate    -> be around the <Landmark> / be near the <Landmark> / go to the <Landmark>
              | hold the <Item> / take the <Item> / possess the <Item>
P            -> <Predicate>
              | <UOp> <Predicate> => {0} ({1})
              | <Predicate> <BinOp> <Predicate> => ({0}) {1} ({2})
              | <UOp> <P> => {0} ({1})
S            -> <Safety> / <Guarantee> / <Obligation> / <Recurrence> / <Persistence> / <Reactivity>
SPrefix      -> always / at all times , => G
SSuffix      -> forever / at all times / all the time => G
Safety       -> <SPrefix> <P> => {0} ({1})
              | <P> <SSuffix> => {1} ({0})
              | <Safety> <BinOp> <Safety> => ({0}) {1} ({2})
GPrefix      -> eventually / at some point => F
NotPredicate -> <UOp> <Predicate> => {0} ({1})
Guarantee    -> <GPrefix> <P> => {0} ({1})
              | guarantee that you will <Predicate> => F ({0})
              | guarantee that you <NotPredicate> => F ({0})
              | <Guarantee> <BinOp> <Guarantee> => ({0}) {1} ({2})
Obligation   -> <Safety> <BinOp> <Guarantee> => ({0}) {1} ({2})
              | <Obligation> <BinOp> <Safety> => ({0}) {1} ({2})
              | <Obligation> <BinOp> <Guarantee> => ({0}) {1} ({2})
Recurrence   -> eventually , <P> and do this repeatedly => G F ({0})
              | <Recurrence> <BinOp> <Recurrence> => ({0}) {1} ({2})
Persistence  -> at some point , start to <P> and keep doing it => F G ({0})
              | <Persistence> <BinOp> <Persistence> => ({0}) {1} ({2})
Reactivity   -> <Recurrence> <BinOp> <Persistence> => ({0}) {1} ({2})
              | <Reactivity> <BinOp> <Recurrence> => ({0}) {1} ({2})
              | <Reactivity> <BinOp> <Persistence> => ({0}) {1} ({2})
"""

FRESH = ("Item", "Landmark")  # objects drawn without replacement within a sentence
# template-level nonterminals, the ones a phrasing key records (see Grammar.phrasing_key)
PHRASAL = ("S", "Safety", "Guarantee", "Obligation", "Recurrence", "Persistence", "Reactivity",
           "SPrefix", "SSuffix", "GPrefix")  # fmt: skip
