"""y per camera picture (`--sn.teaching_rule per_picture`) in the end designs' two-camera world,
through the real presample and score stages.

At the cylinder's left design a grasp at the place but skewed 10 deg changes the picture from
above (the angle) and hardly the one along the closing axis (the place); one count over the
stacked image weighs it against the place's calibrated threshold and calls it "the same"
(bench_teaching_pictures.json: 100 % of such grasps), where each picture's own threshold
calls it "different". The score stage must read the pictures from the world the pre-samples
were made in and keep one threshold per picture with the SN.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore
from siamgrasp.datasets.records import LABEL_DIFFERENT, LABEL_SAME
from siamgrasp.models.siamese import load_siamese
from siamgrasp.models.teaching import calibrate
from siamgrasp.pipeline.presample import PRESAMPLES
from siamgrasp.pipeline.score import SN, load_presample_set
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.config import (
    GripperConfig,
    PhysicsConfig,
    SceneConfig,
)
from siamgrasp.worlds import CONVERGED_NOSLIP_ITERATIONS

END_WORLD = WorldConfig(
    optimum="left",
    physics=PhysicsConfig(noslip_iterations=CONVERGED_NOSLIP_ITERATIONS, noslip_while_closing=True),
    scene=SceneConfig(side_view="closing_axis_and_above"),
    gripper=GripperConfig(pad_contact="soft_finger"),
)
END_WORLD_OPTIONS = (
    "--world.optimum", "left",
    "--world.scene.side_view", "closing_axis_and_above",
    "--world.physics.noslip_iterations", str(CONVERGED_NOSLIP_ITERATIONS),
    "--world.physics.noslip_while_closing", "true",
    "--world.gripper.pad_contact", "soft_finger",
)  # fmt: skip


def cli(*args: str | Path) -> int:
    return main([str(a) for a in args])


def held_at_design(world: PickingWorld, scene: int, skew_deg: float) -> np.ndarray:
    world.reset(seed=scene, n_objects=1)
    pose = world.optimum_grasps()[0]
    outcome = world.grasp(pose.x, pose.y, pose.theta + math.radians(skew_deg))
    assert outcome.success and outcome.side is not None
    return outcome.side


@pytest.fixture(scope="module")
def scored_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("pictures")
    assert cli("presample", "--root", root, "--seed", 0, *END_WORLD_OPTIONS) == 0
    collect = ("collect", "--root", root, "--seed", 1, "--episodes", 2, *END_WORLD_OPTIONS)
    assert cli(*collect) == 0
    score = ("score", "--root", root, "--seed", 0, "--teaching_rule", "per_picture")
    assert cli(*score, "--pretrain_steps", 5, "--train_steps", 5) == 0
    return root


def test_each_picture_keeps_its_own_threshold_and_a_skew_at_the_place_is_different(
    scored_root: Path,
) -> None:
    store = RunStore(scored_root)
    pre = load_presample_set(store.latest(PRESAMPLES))
    assert pre.pictures == 2  # read from the world the pre-samples were made in
    _net, config, per_picture = load_siamese(store.latest(SN, kind="checkpoint").path)
    assert config.teaching_rule == "per_picture" and per_picture.rule == "per_picture"
    assert len(per_picture.thresholds) == 2
    one_count = calibrate(
        pre.images[pre.optimal], pre.images[~pre.optimal], per_picture.pixel_threshold
    )
    world = PickingWorld(END_WORLD)
    for scene in (200, 201):
        straight, skewed = held_at_design(world, scene, 0.0), held_at_design(world, scene, 10.0)
        labels = {
            name: [t.label_against(image, pre.optimum_images) for image in (straight, skewed)]
            for name, t in (("one_count", one_count), ("per_picture", per_picture))
        }
        assert labels["per_picture"] == [LABEL_SAME, LABEL_DIFFERENT], (scene, labels)
        assert labels["one_count"] == [LABEL_SAME, LABEL_SAME], (scene, labels)
