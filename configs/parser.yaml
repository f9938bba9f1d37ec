# Parser stage (docs/spec.md §5):
#   python -m ltl_torchrl.trainer --config-name parser [key=value ...]
# Every key is checked against ltl_torchrl/trainer/parser_config.py:Config (unknown keys fail).
defaults:
  - hydra_defaults
  - _self_

stage: parser
method: supervised          # supervised | seq2seq (weak supervision: configs/parser_weak.yaml)
seed: 0
threads: 1                  # torch threads (2-core machines: 1)

data:
  dir: data/machine         # {train,val}.jsonl; relative paths are from the repo root

model:                      # ltl_torchrl.models.ParserConfig
  emb_dim: 50               # 50 = GloVe 6B-50d (used when the `glove` extra is installed)
  enc_hidden: 128           # BiLSTM units per direction
  dec_hidden: 256
  dec_emb: 32
  attn_dim: 128
  layers: 2
  dropout: 0.2
  max_len: 20               # formula length budget (tokens); the longest machine formula is 17
  max_words: 100
  generator: true
  glove: true
  embeddings: frozen        # with glove: frozen (fixed glove.6B.50d rows for every word, unseen
                            # ones too; emb_dim 50) | finetune (train the GloVe-initialised rows)
  negation: false
  next: false

seq2seq:                    # method=seq2seq: ltl_torchrl.models.seq2seq.Seq2SeqConfig
  emb_dim: 50
  hidden: 256
  layers: 2
  obs_dim: 64
  act_emb: 16
  dropout: 0.2
  max_words: 100
  glove: true

optim:
  lr: 1.0e-3
  lr_decay: 1.0             # epoch e trains at lr * lr_decay ** e
  batch_size: 32
  epochs: 40
  grad_clip: 5.0

loss:
  gen_coeff: 0.1            # α of J_GEN

run:
  root: runs
  name: parser-${method}
  resume: true
  max_minutes: 20
  export: checkpoints/parser-${method}.pt   # the best-validation model (atomic writes)
  overwrite: false          # true: the export may replace a released file in checkpoints/

logger:
  wandb: true
  wandb_mode: offline
  project: ltl_torchrl
  tensorboard: false
  video_interval: 1         # weak methods: rendered executions every N epochs (0: off)
