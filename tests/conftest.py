"""Shared test settings: one torch thread, and a critic cache of the test session's own."""

import os
import tempfile

import torch

torch.set_num_threads(1)
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ["VIAS_CACHE_DIR"] = tempfile.mkdtemp(prefix="vias-test-cache-")
