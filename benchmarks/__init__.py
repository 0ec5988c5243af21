"""The benchmarks and investigations of siamgrasp, run from the repository root as modules:
`python -m benchmarks.NAME [--help]` (benchmarks/README.md). Their shared helpers are in
`benchmarks/common.py`.

Importing the package sets the environment every script of it runs in. numpy, torch, MuJoCo
and the Hugging Face libraries read it when they are imported, and Python runs this file
before any line of a script of the package, whatever order the script's imports are in.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # render off-screen: no display needed
os.environ.setdefault("OMP_NUM_THREADS", "1")  # one thread per process; a script pins more
os.environ.setdefault("HF_HUB_OFFLINE", "1")  # every dataset is local: never ask the hub
