"""Test-wide settings: one torch thread (small ops are far slower with two on these machines)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

torch.set_num_threads(1)
