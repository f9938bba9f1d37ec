# Planner pretraining (docs/spec.md §4): python -m ltl_torchrl.trainer --config-name planner
# Defaults: the recipe of checkpoints/planner-narrow.pt, the first of three stages: a memory of
# the cells seen, 10 epochs of imitation of the oracle, then 8 DAgger rounds taught by the
# window-limited expert (~2 h on 2 cores). Its runs/planner/dagger.pt then teaches the wide
# student checkpoints/planner-wide.pt (--config-name planner_wide), which --config-name
# planner_more fine-tunes into the released checkpoints/planner.pt.
# checkpoints/planner-nomemory.pt (oracle imitation only, no memory, 37 min; docs/planner.md):
#   python -m ltl_torchrl.trainer --config-name planner model.memory_hidden=0 dagger.rounds=0 \
#     dagger.expert=oracle dagger.episodes=20000 run.name=planner-nomemory \
#     run.export=checkpoints/planner-nomemory.pt
# Every value of the schema (ltl_torchrl/trainer/planner.py: Config) is named here once.
# Released settings (Kuo et al.) differ where marked `released:`; docs/planner.md says why.
defaults:
  - hydra_defaults
  - _self_

stage: planner
seed: 0
threads: 1

env:
  n_envs: 128
  max_nodes: 32  # grounded trees of <= 16-symbol formulas have <= 32 nodes
  class_max_size: 16
  general_max_size: 10
  p_general: 0.3
  class_weights: null
  formulas: null
  heldout_fraction: 0.1
  feasible_only: true
  feasible_maps: 2
  max_formulas: 8192
  horizon: 20
  shaping: 0.0  # potential-based reward shaping coefficient (0: off; docs/planner.md)
  shaping_world: true  # the potential also counts the distance to the next subgoal's object
  shaping_form: linear  # linear (-c * to-go) or value (c * gamma ** to-go)
  shaping_gamma: null  # discount of the shaping; null: loss.gamma

model:
  obs_hidden: 64
  rnn_hidden: 64
  out_state: 32
  detach_state: false
  memory_hidden: 64  # > 0: also read the memory of the cells seen so far (docs/spec.md §2.6,
                     # beyond the paper; docs/planner.md)
  init: ""  # a planner file (another run's run.export) whose weights start the run; same sizes

collector:
  kind: single
  frames_per_batch: 2048
  total_frames: -1
  num_workers: 2
  device: cpu

loss:
  gamma: 0.9
  lmbda: 0.95
  entropy_coeff: 0.05  # released: 0.1 (annealed to train.entropy_coeff_final)
  critic_coeff: 0.5
  loss_critic_type: l2
  normalize_advantage: true
  bptt: false  # gradients stop at the stored recurrent state, as the released code
  kind: ppo  # ppo (TorchRL ClipPPOLoss) or a2c (TorchRL A2CLoss: checkpoints/planner-a2c.pt)
  clip_epsilon: 0.2  # kind=ppo only

imitation:  # behaviour cloning of oracle demonstrations before A2C/PPO (docs/planner.md)
  epochs: 10  # 0: off (the released code: RL only)
  demos: 80000
  batch_size: 128
  lr: 1.0e-3  # then optim.lr for A2C/PPO
  max_grad_norm: 5.0
  critic_coeff: 0.5
  labels: demo  # demo: the oracle's actions | expert: the demonstrations relabelled by
                # dagger.expert

dagger:  # after behaviour cloning: the planner executes, the teacher (dagger.expert) labels its
         # states
  rounds: 8  # 0: behaviour cloning only
  episodes: 10000  # executions per round
  epochs: 1  # imitation epochs over demos + all labelled executions, per round
  greedy: false  # sample the executions from the planner
  lr: 3.0e-4  # learning rate of the DAgger epochs
  expert: belief  # labels: oracle (sees the whole map) or belief (only the cells seen so far)
  samples: 8  # belief: consistent maps drawn per labelled state
  position: false  # belief: the expert also knows where the robot stands (a privileged teacher)
  demos: true  # keep the behaviour-cloning demonstrations in the DAgger aggregate
  init: ""  # another run's dagger.pt: its labelled executions join the aggregate from the start

optim:
  name: adam  # released: rmsprop
  lr: 1.0e-3
  alpha: 0.99
  eps: 1.0e-5
  max_grad_norm: 0.5
  anneal_lr: false

train:
  total_frames: 5000000
  max_minutes: 0  # A2C/PPO budget after imitation (resumes count); 0: none, as for every
                  # imitation-trained planner in checkpoints/ (fine-tuning measured neutral to
                  # harmful, with the behaviour-cloning term level: configs/planner_rl.yaml,
                  # docs/planner.md); RL only (checkpoints/planner-a2c.pt): 42
  minibatches: 16  # 16 updates of 128 frames per 2048-frame batch (released: 1 update)
  epochs: 2  # passes over each batch (checkpoints/planner-a2c.pt: 1)
  entropy_coeff_final: 0.01
  bc_coeff: 0.0  # > 0: each RL update also imitates a replay-buffer batch of oracle
                 # demonstrations with this weight (configs/planner_rl.yaml)

eval:
  interval: 25
  per_class: 100
  general: 200
  seed: 2020

logger:
  wandb: true
  wandb_mode: offline
  project: ltl_torchrl
  tensorboard: false
  video_interval: 1  # rendered executions of two held-out items every N evaluations (0: off)

run:
  root: runs
  name: planner
  checkpoint_interval: 10
  resume: true
  export: checkpoints/planner-narrow.pt
