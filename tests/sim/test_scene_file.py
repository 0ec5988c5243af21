"""`siamgrasp scene`: a scene file MuJoCo's viewer opens, at rest when play is pressed."""

import mujoco
import numpy as np

from siamgrasp.cli import main
from siamgrasp.sim import PickingWorld, WorldConfig


def test_the_scene_file_holds_the_settled_scene_and_stays_at_rest(tmp_path):
    out = tmp_path / "scene.xml"
    assert main(["scene", "--out", str(out), "--seed", "2", "--n_obj", "3"]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("scene").id)
    world = PickingWorld(WorldConfig())
    world.reset(seed=2, n_objects=3)
    for i in world.object_indices_left:  # the objects as reset settled them (file precision)
        body = model.body(f"obj{i}").id
        mujoco.mj_forward(model, data)
        assert np.allclose(data.xpos[body], world.data.xpos[world._obj_body[i]], atol=1e-3)
    for _ in range(500):  # one second of play: nothing flies off, unused slots included
        mujoco.mj_step(model, data)
    assert np.abs(data.qvel).max() < 1e-2
    assert np.abs(data.xpos[:, 2]).max() <= 50.0 + 1e-6
