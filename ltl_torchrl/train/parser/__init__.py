"""Parser training (docs/parser.md, docs/weak.md): the stage (:mod:`.stage`, which dispatches on
``method``), its schema (:mod:`.config`), one module per method (:mod:`.supervised`,
:mod:`.seq2seq`, :mod:`.weak` for ``reinforce`` / ``iml``) and weak supervision's settings
checks (:mod:`.checks`), IML memory (:mod:`.memory`) and collector workers (:mod:`.workers`)."""
