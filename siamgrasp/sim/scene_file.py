"""`siamgrasp scene`: one seeded scene of the cell as an MJCF file with its state as a
keyframe, to open in MuJoCo's own viewer (`python -m mujoco.viewer --mjcf FILE`, then load
the keyframe "scene")."""

import os
from dataclasses import dataclass, field
from pathlib import Path

from siamgrasp.config_checks import positive
from siamgrasp.sim.config import WorldConfig
from siamgrasp.sim.world import PickingWorld


@dataclass(frozen=True)
class SceneFileConfig:
    n_obj: int = 5  # objects on the table
    world: WorldConfig = field(default_factory=WorldConfig)  # the robot cell

    def __post_init__(self) -> None:
        positive("SceneFileConfig", "n_obj", self.n_obj)
        self.world.require_room("SceneFileConfig", "n_obj", self.n_obj)


def write_scene_file(out: Path, config: SceneFileConfig, seed: int) -> Path:
    """The scene `reset(seed)` lays out, settled, written to `out` (complete or not at all)."""
    world = PickingWorld(config.world)
    world.reset(seed=seed, n_objects=config.n_obj)
    out = Path(out)
    partial = out.with_name(f".{out.name}.{os.getpid()}.partial")
    try:
        partial.write_text(world.scene_mjcf())
        partial.replace(out)
    finally:
        partial.unlink(missing_ok=True)
    return out
