"""The simulated cell: oracle grasps, off-centre grasps, camera 2, determinism, faults."""

import math

import numpy as np
import pytest

from siamgrasp.errors import ConfigError, PhysicsFault
from siamgrasp.robot import GraspingRobot, GraspOutcome
from siamgrasp.sim import OBJECT_KINDS, GripperConfig, PhysicsConfig, PickingWorld, WorldConfig
from siamgrasp.sim.config import PAD_CONTACT_CONDIM
from siamgrasp.sim.demo import _along_object

N_SCENES = 40
PIXEL_THRESHOLD = 40  # a pixel "differs" when a channel changes by more than this


@pytest.fixture(scope="module")
def cylinder_world() -> PickingWorld:
    return PickingWorld(WorldConfig(object="cylinder"))


def _changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    return int((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > PIXEL_THRESHOLD).sum())


def _grasp_first(world: PickingWorld, seed: int, n_objects: int, offset: float) -> GraspOutcome:
    world.reset(seed=seed, n_objects=n_objects)
    return world.grasp(*_along_object(world.optimum_grasps()[0], offset))


@pytest.mark.parametrize("kind", OBJECT_KINDS)
def test_oracle_grasps_meet_condition_1(kind: str) -> None:
    world = PickingWorld(WorldConfig(object=kind))
    strict = 0
    for seed in range(N_SCENES):
        n_objects = 1 + seed % 5
        obs = world.reset(seed=seed, n_objects=n_objects)
        assert obs.n_objects == n_objects and obs.top.shape == (300, 300, 3)
        optima = world.optimum_grasps()
        assert len(optima) == n_objects
        target = seed % n_objects
        indices = world.object_indices_left
        outcome = world.grasp(*optima[target])
        strict += outcome.strict
        if outcome.success:
            assert outcome.object_index == indices[target]
            assert outcome.side is not None and outcome.side.shape == (300, 300, 3)
            assert outcome.width > world.config.gripper.success_width
            assert world.n_objects_left == n_objects - 1
    assert strict >= 0.95 * N_SCENES, f"{kind}: {strict}/{N_SCENES} oracle grasps met condition 1"


def test_oracle_outcome_ground_truth(cylinder_world: PickingWorld) -> None:
    cylinder_world.reset(seed=7, n_objects=3)
    indices = cylinder_world.object_indices_left
    optimum = cylinder_world.optimum_grasps()[1]
    outcome = cylinder_world.grasp(*optimum)
    assert outcome.success and outcome.strict
    assert outcome.object_index == indices[1]
    assert outcome.position_error_cm == pytest.approx(0.0, abs=1e-9)
    assert outcome.angle_error_deg == pytest.approx(0.0, abs=1e-9)
    assert outcome.optimum == pytest.approx(optimum)
    # A 3 cm x 17 cm cylinder held at its centre stays level and fills the pads' gap.
    assert outcome.tilt_deg < 2.0
    assert outcome.width == pytest.approx(0.03, abs=0.004)
    assert cylinder_world.object_indices_left == [indices[0], indices[2]]


@pytest.mark.parametrize("offset", [0.03, -0.03])
def test_cylinder_off_centre_succeeds_but_fails_condition_1(
    cylinder_world: PickingWorld, offset: float
) -> None:
    for seed in range(5):
        outcome = _grasp_first(cylinder_world, seed, 1 + seed % 3, offset)
        assert outcome.success and not outcome.strict
        assert outcome.position_error_cm == pytest.approx(3.0, abs=1e-6)
        assert outcome.angle_error_deg == pytest.approx(0.0, abs=1e-6)
        assert outcome.tilt_deg > 15.0  # the off-centre hold droops


def test_condition_1_angle_limit(cylinder_world: PickingWorld) -> None:
    cylinder_world.reset(seed=3, n_objects=1)
    x, y, theta = cylinder_world.optimum_grasps()[0]
    outcome = cylinder_world.grasp(x, y, theta + math.radians(10))
    assert outcome.success and not outcome.strict
    assert outcome.angle_error_deg == pytest.approx(10.0, abs=1e-6)


def test_camera_2_shows_off_centre_grasps(cylinder_world: PickingWorld) -> None:
    centre = [_grasp_first(cylinder_world, seed, 2, 0.0).side for seed in range(4)]
    off = [_grasp_first(cylinder_world, seed, 2, 0.03).side for seed in range(2)]
    same = max(_changed_pixels(centre[0], c) for c in centre[1:])
    different = min(_changed_pixels(c, o) for c, o in zip(centre, off, strict=False))
    assert different > 5 * max(same, 1), (same, different)


def test_same_seed_same_bytes_fresh_or_reused(cylinder_world: PickingWorld) -> None:
    def trial(world: PickingWorld) -> tuple[bytes, bytes, GraspOutcome]:
        obs = world.reset(seed=11, n_objects=4)
        outcome = world.grasp(*_along_object(world.optimum_grasps()[2], 0.02))
        assert outcome.side is not None
        return obs.top.tobytes(), outcome.side.tobytes(), outcome

    cylinder_world.reset(seed=99, n_objects=5)  # leave the reused world in another state
    cylinder_world.grasp(*cylinder_world.optimum_grasps()[0])
    top_a, side_a, out_a = trial(cylinder_world)
    top_b, side_b, out_b = trial(PickingWorld(WorldConfig(object="cylinder")))
    assert top_a == top_b and side_a == side_b
    for name in ("success", "width", "strict", "position_error_cm", "object_index", "tilt_deg"):
        assert getattr(out_a, name) == getattr(out_b, name), name
    assert cylinder_world.observe().top.tobytes() == cylinder_world.observe().top.tobytes()


def test_missed_grasp_leaves_the_scene(cylinder_world: PickingWorld) -> None:
    cylinder_world.reset(seed=5, n_objects=1)
    before = cylinder_world.optimum_grasps()[0]
    # The same yaw, 12 cm across the object's axis from it: an empty spot of the table.
    x = before.x + 0.12 * math.cos(before.theta)
    y = before.y + 0.12 * math.sin(before.theta)
    outcome = cylinder_world.grasp(x, y, before.theta)
    assert not outcome.success and outcome.side is None and not outcome.strict
    assert outcome.width == pytest.approx(0.0, abs=0.002)
    assert outcome.object_index == 0
    assert outcome.position_error_cm == pytest.approx(12.0, abs=1e-6)
    assert cylinder_world.n_objects_left == 1
    assert cylinder_world.optimum_grasps()[0] == pytest.approx(before, abs=1e-4)


def test_grasp_on_an_empty_table(cylinder_world: PickingWorld) -> None:
    cylinder_world.reset(seed=6, n_objects=1)
    cylinder_world.grasp(*cylinder_world.optimum_grasps()[0])
    assert cylinder_world.n_objects_left == 0
    assert cylinder_world.observe().n_objects == 0
    outcome = cylinder_world.grasp(0.0, 0.0, 0.0)
    assert not outcome.success and outcome.object_index == -1
    assert math.isnan(outcome.position_error_cm)


@pytest.mark.parametrize("n_objects", [0, 6])
def test_bad_object_count_is_a_config_error(cylinder_world: PickingWorld, n_objects: int) -> None:
    with pytest.raises(ConfigError, match=r"n_objects must be an int in \[1, 5\]"):
        cylinder_world.reset(seed=0, n_objects=n_objects)


def test_physics_faults_are_raised(cylinder_world: PickingWorld) -> None:
    cylinder_world.reset(seed=1, n_objects=2)
    cylinder_world.data.qvel[:] = np.nan
    with pytest.raises(PhysicsFault, match="diverged"):
        cylinder_world.grasp(0.0, 0.0, 0.0)
    cylinder_world.reset(seed=1, n_objects=2)
    adr = cylinder_world.model.joint("obj1_free").qposadr[0]
    cylinder_world.data.qpos[adr : adr + 3] = (0.5, 0.0, 0.02)  # beyond the table's edge
    with pytest.raises(PhysicsFault, match="object 1 left the table"):
        cylinder_world.grasp(0.0, 0.0, 0.0)


def test_a_scene_that_never_settles_is_a_fault() -> None:
    world = PickingWorld(WorldConfig(physics=PhysicsConfig(settle_speed=1e-12, settle_retries=2)))
    with pytest.raises(PhysicsFault, match="did not settle after 3 placements"):
        world.reset(seed=0, n_objects=1)


def test_picking_world_is_a_grasping_robot(cylinder_world: PickingWorld) -> None:
    assert isinstance(cylinder_world, GraspingRobot)
    x_min, x_max, y_min, y_max = cylinder_world.workspace
    assert x_min < 0 < x_max and y_min < 0 < y_max


def test_as_held_errors_follow_the_hold(cylinder_world: PickingWorld) -> None:
    """As held: the oracle grasp holds at the optimum, an off-centre one where it closed, and
    the closing jaws turn a centred skew into line (the commanded angle error is not kept)."""
    oracle = _grasp_first(cylinder_world, seed=3, n_objects=1, offset=0.0)
    assert oracle.held_position_error_cm < 0.2 and oracle.held_angle_error_deg < 1.0
    off = _grasp_first(cylinder_world, seed=3, n_objects=1, offset=0.03)
    assert off.held_position_error_cm == pytest.approx(3.0, abs=0.3)
    cylinder_world.reset(seed=3, n_objects=1)
    best = cylinder_world.optimum_grasps()[0]
    skewed = cylinder_world.grasp(best.x, best.y, best.theta + math.radians(20.0))
    assert skewed.success and skewed.angle_error_deg == pytest.approx(20.0, abs=1e-6)
    assert skewed.held_angle_error_deg < 10.0
    cylinder_world.reset(seed=3, n_objects=1)
    missed = cylinder_world.grasp(0.6, 0.6, 0.0)  # nothing there: nothing held
    assert not missed.success and math.isnan(missed.held_position_error_cm)


def test_parked_slots_neither_collide_nor_move(cylinder_world: PickingWorld) -> None:
    """Unused object slots wait below the table without collisions or gravity: they take no
    part in the physics (they used to be launched off the table plane at every reset)."""
    world = cylinder_world
    world.reset(seed=3, n_objects=2)
    parked = [i for i in range(world.config.max_objects) if i not in world.object_indices_left]
    assert parked
    before = {i: world.data.qpos[world._obj_q[i] : world._obj_q[i] + 7].copy() for i in parked}
    _grasp_first(world, seed=3, n_objects=2, offset=0.0)
    for i in parked:
        q, d = world._obj_q[i], world._obj_d[i]
        assert np.array_equal(world.data.qpos[q : q + 7], before[i])
        assert not world.data.qvel[d : d + 6].any()
        assert not world.model.geom_contype[world._obj_geoms[i]].any()
    for i in world.object_indices_left:
        assert world.model.geom_contype[world._obj_geoms[i]].all()


def test_pad_contacts_are_points_unless_soft_finger() -> None:
    """The cell's pads are MuJoCo's point contacts (its XML as before the option, so its
    models and hashes); soft-finger pads add torsional friction (condim 4)."""
    assert "condim" not in PickingWorld(WorldConfig()).scene_mjcf()
    for contact, condim in PAD_CONTACT_CONDIM.items():
        world = PickingWorld(WorldConfig(gripper=GripperConfig(pad_contact=contact)))
        pads = [int(world.model.geom(name).condim[0]) for name in ("pad_l", "pad_r")]
        assert pads == [condim, condim]
    with pytest.raises(ConfigError, match="pad_contact"):
        GripperConfig(pad_contact="patch")
