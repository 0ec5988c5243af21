"""The command line's shape: building its parser loads no heavy package."""

import subprocess
import sys

from siamgrasp.cli.parsers import build_parser
from siamgrasp.pipeline.run_config import PRESETS

PROBE = (
    "import sys; from siamgrasp.cli.parsers import build_parser; build_parser(); "
    "print(' '.join(m for m in ('mujoco', 'torch', 'draccus') if m in sys.modules))"
)


def test_building_the_parser_imports_neither_mujoco_torch_nor_draccus():
    loaded = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, check=True
    ).stdout.split()
    assert loaded == []


def test_the_preset_option_offers_exactly_the_presets():
    run = build_parser()._subparsers._group_actions[0].choices["run"]
    (preset,) = [action for action in run._actions if action.dest == "preset"]
    assert tuple(preset.choices) == tuple(PRESETS)
