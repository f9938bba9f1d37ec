# Planner pretraining (docs/spec.md §4): python -m ltl_torchrl.trainer --config-name planner
# The recipe of checkpoints/planner-narrow.pt, the first of three stages, is the schema's
# defaults (ltl_torchrl/train/planner/config.py:Recipe, which checks every key; its base
# Config keeps the released code's settings, Kuo et al.; docs/planner.md says why they differ):
# a memory of the cells seen, 10 epochs of imitation of the oracle, then 8 DAgger rounds taught
# by the window-limited expert (~2 h on 2 cores). Its runs/planner/dagger.pt then teaches the
# wide student checkpoints/planner-wide.pt (--config-name planner_wide), which --config-name
# planner_more fine-tunes into the released checkpoints/planner.pt.
# checkpoints/planner-nomemory.pt (oracle imitation only, no memory, 37 min; docs/planner.md):
#   python -m ltl_torchrl.trainer --config-name planner model.memory_hidden=0 dagger.rounds=0 \
#     dagger.expert=oracle dagger.episodes=20000 run.name=planner-nomemory \
#     run.export=checkpoints/planner-nomemory.pt
defaults:
  - hydra_defaults
  - _planner                                      # the schema's defaults: the recipe
  - variant: machine        # after _planner, which applies variant/planner/<variant>
  - logger: wandb
  - _self_

stage: planner
