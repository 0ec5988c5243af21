"""Test-wide environment: offline hub, a private datasets cache, CPU rendering, one thread."""

import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("HF_DATASETS_CACHE", tempfile.mkdtemp(prefix="siamgrasp-hf-cache-"))
os.environ.setdefault("OMP_NUM_THREADS", "1")
