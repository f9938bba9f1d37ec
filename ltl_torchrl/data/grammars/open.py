"""The open-lexicon grammar: the machine grammar's formula shapes in many more words and templates.

Beyond Appendix A it has verb and object synonyms (each object's synonyms name only it),
many temporal phrases, suffix/prefix and passive-ish orders, ``either ... or`` / ``both ...
and`` / ``as well as``, sequencing ``first X, then Y`` => ``F (X & F Y)`` and ``X until Y`` =>
``X U Y``.  Sequencing and until are labelled ``guarantee``: both are co-safety (satisfied
by a finite good prefix), Manna and Pnueli's guarantee class.  Avoidance (``never X``, ``avoid
X-ing``, ``stay away from X``, ``do not ever X`` => ``G ! X``, a safety clause that joins the
others; ``Y without X-ing`` => ``Y & G ! X``) sits behind the negation switch like the machine
grammar's ``UOp``; a bare ``not`` inside a clause (``eventually do not X`` => ``F ! X``) is not
generated, as it says almost nothing about behaviour.
"""

RULES = r"""
# ---- objects: determiner + a synonym that names one object only -------------------------
Det          -> the / that / this
Item         -> <Det> <Apple> / <Det> <Orange> / <Det> <Pear> => {1}
Landmark     -> <Det> <Flag> / <Det> <House> / <Det> <Tree> => {1}
Apple        -> apple / red apple / shiny apple / crisp apple / red fruit / round red fruit => apple
Orange       -> orange / tangerine / mandarin / clementine / citrus fruit / orange fruit => orange
Pear         -> pear / ripe pear / juicy pear / green pear / yellow pear / bartlett pear => pear
Flag         -> flag / banner / flagpole / pennant / little flag / striped banner => flag
House        -> house / home / cottage / cabin / hut / little house / wooden cabin => house
Tree         -> tree / oak / oak tree / big tree / tall tree / pine tree / old tree => tree

# ---- predicates: imperative, -ing and clause forms ----------------------------------------
ItemVerb     -> hold / take / possess / grab / pick up / fetch / get your hands on / collect
              / carry / have / obtain / acquire / snatch / seize / gather / retrieve / get
              / secure / grasp / lift / take hold of / lay your hands on / get hold of / pocket
              / nab / procure / keep hold of / hang on to
ItemVerbIng  -> holding / taking / possessing / grabbing / picking up / fetching / collecting
              / getting your hands on / carrying / having / obtaining / acquiring / snatching
              / seizing / gathering / retrieving / securing / grasping / lifting / pocketing
              / taking hold of / laying your hands on / getting hold of / hanging on to
PlaceVerb    -> be around / be near / go to / visit / approach / stand next to / stand by
              / stand beside / walk to / head to / move to / get close to / be next to / reach
              / stay near / come to / travel to / be beside / be close to / hang around
              / make your way to / go over to / wander over to / proceed to / arrive at / get to
              / run to / stroll to / drop by / head over to / be in the vicinity of / go near
              / linger near / find your way to / be adjacent to / pay a visit to
PlaceVerbIng -> being around / being near / going to / visiting / approaching / standing by
              / standing next to / standing beside / walking to / heading to / moving to
              / getting close to / being next to / reaching / staying near / coming to
              / travelling to / being beside / being close to / hanging around / lingering near
              / making your way to / going over to / wandering over to / proceeding to
              / arriving at / running to / strolling to / dropping by / being in the vicinity of
Predicate    -> <ItemVerb> <Item> / <PlaceVerb> <Landmark> => {1}
PredicateIng -> <ItemVerbIng> <Item> / <PlaceVerbIng> <Landmark> => {1}
State        -> you are holding <Item> / you have <Item> / you are carrying <Item> => {0}
              | you keep <Item> in your hands / you hang on to <Item> => {0}
              | <Item> is in your hands / <Item> stays in your possession => {0}
              | you are near <Landmark> / you are next to <Landmark> / you are close to <Landmark>
              / you stay beside <Landmark> / you are standing by <Landmark>
              / you remain near <Landmark> / <Landmark> is within reach => {0}
BinOp        -> and / as well as / and also => &
              | or / or else / or alternatively / or perhaps => |
UOp          -> do not / don't / you should not / you must not / you may not => !
P            -> <Predicate>
              | <Predicate> <BinOp> <Predicate> => ({0}) {1} ({2})
              | either <Predicate> or <Predicate> => ({0}) | ({1})
              | both <Predicate> and <Predicate> => ({0}) & ({1})
PIng         -> <PredicateIng>
              | <PredicateIng> <BinOp> <PredicateIng> => ({0}) {1} ({2})
              | either <PredicateIng> or <PredicateIng> => ({0}) | ({1})
              | both <PredicateIng> and <PredicateIng> => ({0}) & ({1})
PState       -> <State>
              | <State> and <State> => ({0}) & ({1})
              | <State> or <State> => ({0}) | ({1})
Ensure       -> make sure that / make sure / ensure that / see to it that / be certain that
              / be sure that / take care that / guarantee that / check that / confirm that
Conj         -> and / and also / , and / , and also / , but / , while / as well as => &
              | , and in addition , / , meanwhile , => &
              | or / or else / , or / , or else / , or alternatively , / or instead => |

S            -> <Safety> / <Guarantee> / <Obligation> / <Recurrence> / <Persistence> / <Reactivity>

# ---- safety: G --------------------------------------------------------------------------
SPrefix      -> always / at all times , / at every moment , / constantly / continually
              / continuously / at every step , / the whole time , / the entire time ,
              / throughout the episode , / for the whole episode , / without exception ,
              / all the time , / every single moment , / from start to finish ,
              / from beginning to end , / at each step , / perpetually / invariably => G
SSuffix      -> forever / at all times / all the time / the whole time / the entire time
              / without interruption / throughout the episode / continuously / nonstop
              / at every step / for the entire run / from start to finish / every single moment
              / for good / at every moment / without a break / permanently / constantly
              / for the rest of the episode / round the clock / day and night => G
Safety       -> <SPrefix> <P> => {0} ({1})
              | <P> <SSuffix> => {1} ({0})
              | <Ensure> <PState> <SSuffix> => {2} ({1})
              | never stop <PIng> / keep <PIng> / keep on <PIng>
              / do not ever stop <PIng> => G ({0})
              | keep <PIng> <SSuffix> / continue <PIng> <SSuffix> => {1} ({0})
              | <Item> must always be in your hands / <Item> must never leave your hands => G ({0})
              | <Item> has to stay in your hands / <Item> should be held at all times => G ({0})
              | <Landmark> must always be near you / you must never be far from <Landmark>
              / you should always stay close to <Landmark>
              / never wander away from <Landmark> => G ({0})
              | <Avoid>
              | <Safety> <Conj> <Safety> => ({0}) {1} ({2})
Avoid        -> never <Predicate> / avoid <PredicateIng> / stay away from <Landmark>
              / keep away from <Landmark> / steer clear of <Landmark>
              / at no point <Predicate> => G ! ({0})
              | <UOp> ever <Predicate> / <UOp> <Predicate> at any point => G ! ({1})

# ---- guarantee: F, sequencing (nested F) and until ----------------------------------------
GPrefix      -> eventually / at some point / at some point , / sooner or later , / sooner or later
              / at some stage , / before the episode ends , / one way or another , / in due course ,
              / ultimately / at one point , / some time / before long , / at least once ,
              / before time runs out , / in time , / before the end , / somehow => F
GSuffix      -> eventually / at some point / sooner or later / by the end / before time runs out
              / some time / at least once / before the end / in the end / at one point
              / before the episode is over / at some stage / one way or another
              / before you finish / in due course / at any moment you like / when you can => F
Task         -> your task is to / your goal is to / you need to / you must / you have to / try to
              / manage to / i want you to / the goal is to / your job is to / your mission is to
              / please / you should / go and / make an effort to / it is your duty to
Guarantee    -> <GPrefix> <P> => {0} ({1})
              | <P> <GSuffix> => {1} ({0})
              | <Ensure> you will <P> / <Task> <P> => F ({1})
              | <Ensure> you <P> <GSuffix> / <Ensure> <PState> <GSuffix> => {2} ({1})
              | <Item> should end up in your hands / <Item> must be picked up => F ({0})
              | <Item> has to be obtained at some point / <Item> needs to be collected => F ({0})
              | <Landmark> should be visited / <Landmark> must be reached at some point => F ({0})
              | <Landmark> needs to be visited at least once => F ({0})
              | <Sequence> / <Until>
              | <Guarantee> <Conj> <Guarantee> => ({0}) {1} ({2})
Sequence     -> first <P> , then <P> / first <P> and then <P> / <P> and then <P>
              / <P> , then <P> / <P> , after that <P> / <P> , and afterwards <P>
              / <P> before you <P> / once you <P> , <P> / after you <P> , <P>
              / start by <PIng> , then <P> / begin by <PIng> and then <P> => F (({0}) & F ({1}))
              | first <P> , then <P> , and finally <P> => F (({0}) & F (({1}) & F ({2})))
              | <P> , then <P> , and then <P> => F (({0}) & F (({1}) & F ({2})))
Until        -> <Predicate> until you <Predicate> / <Predicate> till you <Predicate>
              / keep <PredicateIng> until you <Predicate>
              / continue <PredicateIng> until you <Predicate>
              / do not stop <PredicateIng> until you <Predicate>
              / carry on <PredicateIng> up until you <Predicate> => ({0}) U ({1})
              | until you <Predicate> , <Predicate> => ({1}) U ({0})

# ---- obligation: safety with guarantee ----------------------------------------------------
Obligation   -> <Safety> <Conj> <Guarantee> / <Guarantee> <Conj> <Safety>
              / <Obligation> <Conj> <Safety> / <Obligation> <Conj> <Guarantee> => ({0}) {1} ({2})
              | <Guarantee> , while <PIng> <SSuffix> => ({0}) & {2} ({1})
              | <Guarantee> <Avoiding> => ({0}) & ({1})
Avoiding     -> without <PIng> / without ever <PIng> / , but without <PIng> / while avoiding <PIng>
              / , avoiding <PIng> / , but never <Predicate> on the way => G ! ({0})

# ---- recurrence: G F ----------------------------------------------------------------------
RPrefix      -> repeatedly , / periodically , / regularly , / every now and then ,
              / from time to time , / again and again , / time and again , / over and over ,
              / infinitely often , / every so often , / on a regular basis , => G F
RSuffix      -> repeatedly / over and over / again and again / over and over again
              / time after time / infinitely often / regularly / time and again / periodically
              / and do this repeatedly / and do it over and over / and keep doing it again and again
              / and repeat this forever / every now and then / from time to time
              / on a regular basis / every so often / as often as you can => G F
Recurrence   -> eventually , <P> and do this repeatedly => G F ({0})
              | <RPrefix> <P> => {0} ({1})
              | <P> <RSuffix> => {1} ({0})
              | <Ensure> <PState> <RSuffix> => {2} ({1})
              | keep coming back to <Landmark> / keep returning to <Landmark> => G F ({0})
              | keep going back to <Landmark> / never stop returning to <Landmark> => G F ({0})
              | return to <Landmark> again and again => G F ({0})
              | <Recurrence> <Conj> <Recurrence> => ({0}) {1} ({2})

# ---- persistence: F G ---------------------------------------------------------------------
FGPrefix     -> from some point on , / from some point onwards , / from a certain point on ,
              / after a while , and from then on , / eventually and for good ,
              / at some point , and ever after , / sooner or later and from then on , => F G
FGSuffix     -> and keep doing it / and keep it that way / and stay that way / and never stop
              / and keep at it forever / and continue forever / from some point on
              / from some point onwards / from some moment on / and keep it up until the end
              / and never stop doing it / and then keep it up for good => F G
NeverStop    -> never stop / keep going forever / keep it up / continue forever
              / stay that way / keep it that way / carry on for good / do it for good
Persistence  -> at some point , start to <P> and keep doing it => F G ({0})
              | <FGPrefix> <P> => {0} ({1})
              | <P> <FGSuffix> => {1} ({0})
              | <GPrefix> start <PIng> and <NeverStop> => F G ({1})
              | end up <PIng> / wind up <PIng> / finish by <PIng> for good => F G ({0})
              | <Persistence> <Conj> <Persistence> => ({0}) {1} ({2})

# ---- reactivity: recurrence with persistence ----------------------------------------------
Reactivity   -> <Recurrence> <Conj> <Persistence> / <Persistence> <Conj> <Recurrence>
              / <Reactivity> <Conj> <Recurrence>
              / <Reactivity> <Conj> <Persistence> => ({0}) {1} ({2})
"""

FRESH = ("Item", "Landmark")  # objects drawn without replacement within a sentence
# template-level nonterminals, the ones a phrasing key records (see Grammar.phrasing_key)
PHRASAL = tuple(
    "S Safety Guarantee Obligation Recurrence Persistence Reactivity Sequence Until Avoid Avoiding"
    " SPrefix"
    " SSuffix GPrefix GSuffix RPrefix RSuffix FGPrefix FGSuffix NeverStop Ensure Task Conj".split()
)
