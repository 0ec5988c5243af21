"""The scanned YCB kinds: hulls in the object frame, mass, settling, oracle grasps, cameras."""

import math

import mujoco
import numpy as np
import pytest
from test_sim_world import _changed_pixels

from siamgrasp.sim import OBJECT_KINDS, PickingWorld, WorldConfig
from siamgrasp.sim.objects import KINDS
from siamgrasp.sim.ycb import SCANS

# Each scanned kind and its scan (siamgrasp/sim/ycb.py's SCANS).
YCB = {
    "ycb_marker": "large_marker",
    "ycb_spoon": "spoon",
    "ycb_scissors": "scissors",
    "ycb_banana": "banana",
}


@pytest.fixture(scope="module", params=sorted(YCB))
def world(request: pytest.FixtureRequest) -> PickingWorld:
    return PickingWorld(WorldConfig(object=request.param))


def _lowest_point(world: PickingWorld, i: int) -> float:
    """The lowest z of object i's hull vertices, in the table frame (m)."""
    m, d = world.model, world.data
    lowest = math.inf
    for g in world._obj_geoms[i]:
        mesh = m.geom_dataid[g]
        start, count = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        local = m.mesh_vert[start : start + count]
        z = d.geom_xpos[g][2] + local @ d.geom_xmat[g].reshape(3, 3)[2]
        lowest = min(lowest, float(z.min()))
    return lowest


def _pose(world: PickingWorld, i: int) -> tuple[np.ndarray, np.ndarray]:
    b = world._obj_body[i]
    return world.data.xpos[b].copy(), world.data.xmat[b].reshape(3, 3).copy()


def test_the_scanned_kinds_are_world_kinds() -> None:
    assert set(YCB) <= set(OBJECT_KINDS) <= set(KINDS)
    for kind in YCB:
        assert {p.kind for p in KINDS[kind].parts} == {"hull"}


@pytest.mark.parametrize("kind", sorted(YCB))
def test_hulls_in_the_object_frame(kind: str) -> None:
    """Lowest vertex on z = 0, long axis along x, centred; one footprint rect per hull,
    bounding exactly that hull seen from above."""
    k = KINDS[kind]
    points = np.concatenate([np.array(p.vertices) for p in k.parts])
    assert points[:, 2].min() == pytest.approx(0.0, abs=1e-12)
    extent = points.max(axis=0) - points.min(axis=0)
    assert extent[0] > 2 * extent[1] > 0
    assert (points.max(axis=0) + points.min(axis=0))[:2] == pytest.approx((0, 0), abs=1e-12)
    assert len(k.footprint) == len(k.parts)
    for part, rect in zip(k.parts, k.footprint, strict=True):
        xy = np.array(part.vertices)[:, :2]
        assert xy.min(axis=0) == pytest.approx((rect.cx - rect.hx, rect.cy - rect.hy))
        assert xy.max(axis=0) == pytest.approx((rect.cx + rect.hx, rect.cy + rect.hy))


def test_mass_and_inertia_come_from_the_hulls(world: PickingWorld) -> None:
    """The scan's mass, uniformly over the hulls; MuJoCo's inertia, not the bundle's
    placeholder 1e-3 kg m^2; the design near the centre of mass, on the object."""
    kind = world.config.object
    b = world._obj_body[0]
    assert world.model.body_mass[b] == pytest.approx(SCANS[YCB[kind]].mass, rel=1e-4)
    assert 1e-7 < world.model.body_inertia[b].min() <= world.model.body_inertia[b].max() < 3e-4
    densities = {p.density for p in KINDS[kind].parts}
    assert len(densities) == 1 and 100 < densities.pop() < 3000
    design, com = world.design, world.model.body_ipos[b]
    assert abs(design.x - com[0]) < 0.01
    assert any(
        abs(design.x - r.cx) <= r.hx and abs(design.y - r.cy) <= r.hy for r in KINDS[kind].footprint
    )


def test_settles_flat_on_the_table_and_lies_still(world: PickingWorld) -> None:
    for seed in range(3):
        world.reset(seed=seed, n_objects=3)
        before = {i: _pose(world, i) for i in world.object_indices_left}
        for i in world.object_indices_left:
            d = world._obj_d[i]
            assert np.abs(world.data.qvel[d : d + 6]).max() < world.config.physics.settle_speed
            assert -0.001 < _lowest_point(world, i) < 0.0005  # resting on z = 0
            z_axis = before[i][1][:, 2]
            assert math.degrees(math.acos(min(1.0, z_axis[2]))) < 2.0  # README: up to 9
        for _ in range(250):  # another half second: nothing moves
            mujoco.mj_step(world.model, world.data)
        for i, (pos, rot) in before.items():
            now_pos, now_rot = _pose(world, i)
            assert np.linalg.norm(now_pos - pos) < 5e-4
            assert np.abs(now_rot - rot).max() < 5e-3


def test_oracle_grasps_meet_condition_1(world: PickingWorld) -> None:
    for seed in range(5):
        n_objects = 1 + seed % 3
        world.reset(seed=seed, n_objects=n_objects)
        target = seed % n_objects
        index = world.object_indices_left[target]
        outcome = world.grasp(*world.optimum_grasps()[target])
        assert outcome.success and outcome.strict, (seed, outcome)
        assert outcome.object_index == index and world.n_objects_left == n_objects - 1
        assert outcome.position_error_cm == pytest.approx(0.0, abs=1e-9)
        assert outcome.angle_error_deg == pytest.approx(0.0, abs=1e-9)
        # As held: the pads closed at the design point, and the hold hangs nearly level. The
        # hulls' irregular sections roll in the pads, about the object's long axis: up to
        # ~10 degrees between the closing line and the design axis (the spoon's neck).
        assert outcome.held_position_error_cm < 1.0, seed
        assert outcome.tilt_deg < 8.0, seed
        assert outcome.held_angle_error_deg < 12.0, seed


def test_both_cameras_see_the_object(world: PickingWorld) -> None:
    """Camera 1 and camera 2 images of the configured size, in which hiding the object's
    geoms changes the pixels where it lies."""
    n = world.config.image_size
    obs = world.reset(seed=4, n_objects=1)
    geoms = world._obj_geoms[0]
    rgba = world.model.geom_rgba[geoms].copy()
    world.model.geom_rgba[geoms, 3] = 0.0
    empty = world.observe().top
    world.model.geom_rgba[geoms] = rgba
    assert obs.top.shape == empty.shape == (n, n, 3)
    changed = np.abs(obs.top.astype(int) - empty.astype(int)).max(axis=2) > 40
    px_area = sum(4 * r.hx * r.hy for r in KINDS[world.config.object].footprint)
    px_area /= world.camera.metres_per_pixel**2
    assert 0.3 * px_area < changed.sum() <= px_area, (changed.sum(), px_area)
    rows, cols = np.nonzero(changed)
    x, y = world.data.xipos[world._obj_body[0]][:2]  # the centre of mass
    assert (cols.mean(), rows.mean()) == pytest.approx(world.camera.table_to_pixel(x, y), abs=6)

    hidden: dict[str, np.ndarray] = {}
    render_side = world._render_side

    def also_without_object(held: int) -> np.ndarray:
        image = render_side(held)
        world.model.geom_rgba[geoms, 3] = 0.0
        hidden["side"] = render_side(held)
        world.model.geom_rgba[geoms] = rgba
        return image

    world._render_side = also_without_object
    try:
        outcome = world.grasp(*world.optimum_grasps()[0])
    finally:
        del world._render_side
    assert outcome.side is not None and outcome.side.shape == (n, n, 3)
    assert _changed_pixels(outcome.side, hidden["side"]) > 1000


def test_the_scene_file_stands_alone_and_stays_at_rest(world: PickingWorld) -> None:
    """The hulls are inline in the scene file (no mesh files to carry along), and the
    settled scene it holds stays at rest when played."""
    world.reset(seed=2, n_objects=3)
    xml = world.scene_mjcf()
    assert "<mesh" in xml and "file=" not in xml
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("scene").id)
    mujoco.mj_forward(model, data)
    for i in world.object_indices_left:
        body = model.body(f"obj{i}").id
        assert np.allclose(data.xpos[body], world.data.xpos[world._obj_body[i]], atol=1e-4)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert np.abs(data.qvel).max() < 1e-2
