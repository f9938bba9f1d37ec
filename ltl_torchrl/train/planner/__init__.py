"""Planner pretraining (docs/planner.md): the stage (:mod:`.pretrain`), its schema
(:mod:`.config`), the imitation and DAgger epochs (:mod:`.imitation`), resumable state and
held-out evaluation (:mod:`.state`) and the factories (:mod:`.utils`)."""
