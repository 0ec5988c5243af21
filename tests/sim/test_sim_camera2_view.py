"""Camera 2 shows every held object in one canonical presentation: marked (+x) end on the right.

Without it, one grasp point gives two mirrored images depending on the object's yaw on the
table (the gripper is symmetric under a half turn), and the pixel teaching signal of the SN
cannot tell the cylinder's left design from its right one.
"""

import math
from typing import get_args

import numpy as np
import pytest

from siamgrasp.models.teaching import (
    DEFAULT_PIXEL_THRESHOLD,
    picture_difference_counts,
    pixel_difference_count,
)
from siamgrasp.robot.camera import wrap_half_turn
from siamgrasp.robot.geometry import along_object
from siamgrasp.sim import GripperConfig, PhysicsConfig, PickingWorld, SceneConfig, WorldConfig
from siamgrasp.sim.config import (
    SIDE_VIEW_ELEVATIONS_DEG,
    PadContact,
    SideView,
    side_view_pictures,
)
from siamgrasp.sim.objects import KINDS, TABLE_RGBA
from siamgrasp.worlds import CONVERGED_NOSLIP_ITERATIONS

LOOKING_DOWN = [view for view, down in SIDE_VIEW_ELEVATIONS_DEG.items() if max(down) > 0]
# Noslip converged while the jaws close: the pads keep most of a skew (last test below).
CONVERGED = PhysicsConfig(noslip_iterations=CONVERGED_NOSLIP_ITERATIONS, noslip_while_closing=True)


def _red_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the cylinder's red cap: (H, W) bool."""
    rgb = image.astype(int)
    return (rgb[..., 0] > 150) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)


@pytest.mark.parametrize("optimum", ["center", "right"])
def test_marked_end_is_on_the_right_whatever_the_yaw(optimum: str) -> None:
    world = PickingWorld(WorldConfig(object="cylinder", optimum=optimum))
    branches = set()
    for seed in range(8):
        world.reset(seed=seed, n_objects=1)
        pose = world.optimum_grasps()[0]
        yaw = math.atan2(
            world.data.xmat[world._obj_body[0]][3], world.data.xmat[world._obj_body[0]][0]
        )
        # Which way the raw camera would see the cap: sin(theta - yaw) is +-1 for this grasp.
        branches.add(math.sin(wrap_half_turn(pose.theta) - yaw) > 0)
        outcome = world.grasp(pose.x, pose.y, pose.theta)
        assert outcome.success and outcome.side is not None
        columns = np.nonzero(_red_mask(outcome.side))[1]
        assert len(columns) > 50, seed
        assert columns.mean() > outcome.side.shape[1] / 2 + 10, (seed, columns.mean())
    assert branches == {True, False}  # both half-turn cases occurred, so the flip was tested


def _held_image(world: PickingWorld, skew_deg: float, offset_cm: float = 0.0) -> np.ndarray:
    """Camera 2 of scene 100's cylinder grasped at its design, skewed and moved along it."""
    world.reset(seed=100, n_objects=1)
    pose = world.optimum_grasps()[0]
    x, y = np.array([pose.x, pose.y]) + along_object(pose.theta) * offset_cm / 100
    outcome = world.grasp(float(x), float(y), pose.theta + math.radians(skew_deg))
    assert outcome.success
    return outcome.side


def test_a_kept_skew_shows_looking_down_and_the_offset_still_shows_halfway() -> None:
    """With noslip converged while the jaws close, the pads keep most of a 5 deg skew; seen
    along the closing axis it changes few pixels, looking down (oblique, above) many, and
    the table is not in those pictures; halfway down, a 1 cm offset along the cylinder (the
    position cue) still changes most of what it does along the closing axis, where from
    above it does not: what bench_skew_hold.py measures, on one scene."""
    skew, offset = {}, {}
    for view in get_args(SideView):
        world = PickingWorld(WorldConfig(physics=CONVERGED, scene=SceneConfig(side_view=view)))
        straight = _held_image(world, 0.0)
        skewed, moved = _held_image(world, 5.0), _held_image(world, 0.0, 1.0)
        skew[view] = pixel_difference_count(straight, skewed, DEFAULT_PIXEL_THRESHOLD)
        offset[view] = pixel_difference_count(straight, moved, DEFAULT_PIXEL_THRESHOLD)
        if view != "closing_axis":
            assert not (_table_mask(straight) | _table_mask(skewed)).any(), view
    for view in LOOKING_DOWN:
        assert skew[view] > 10 * max(skew["closing_axis"], 1), (view, skew)
    assert offset["oblique"] > 0.75 * offset["closing_axis"] > offset["above"], offset
    assert offset["closing_axis_and_above"] > 2 * offset["above"], offset


def _inward_image(world: PickingWorld, skew_deg: float, offset_cm: float) -> np.ndarray:
    """Camera 2 of scene 100's cylinder grasped `offset_cm` from its design toward its middle
    (the object's own axis, whatever the grasp's skew), skewed by `skew_deg`."""
    world.reset(seed=100, n_objects=1)
    pose = world.optimum_grasps()[0]
    body = world.model.body(f"obj{world.object_indices_left[0]}").id
    along = world.data.xmat[body].reshape(3, 3)[:2, 0]  # the object's +x on the table
    inward = -math.copysign(offset_cm, KINDS["cylinder"].design(world.config.optimum).x)
    x, y = np.array([pose.x, pose.y]) + along * inward / 100
    outcome = world.grasp(float(x), float(y), pose.theta + math.radians(skew_deg))
    assert outcome.success
    return outcome.side


def test_two_cameras_keep_a_skewed_inward_grasp_apart_from_the_design() -> None:
    """At an end design a skew deepens the droop of a grasp further inward until, obliquely,
    it looks as much like the design's straight grasp as the design's own 5 deg skew does
    (bench_skew_hold.py's `end_design`); with the closing axis and from above stacked, the
    droop and the yaw show apart, and every such grasp stays clearly further off."""
    ratio = {}
    for view in ("oblique", "closing_axis_and_above"):
        scene = SceneConfig(side_view=view)
        world = PickingWorld(WorldConfig(physics=CONVERGED, optimum="left", scene=scene))
        design = _inward_image(world, 0.0, 0.0)
        skewed_design = max(_pixels(design, _inward_image(world, k, 0.0)) for k in (-5, 5))
        inward = min(_pixels(design, _inward_image(world, k, 1.5)) for k in (-20, 0, 20))
        ratio[view] = inward / skewed_design
    assert ratio["oblique"] < 1.5 < ratio["closing_axis_and_above"], ratio


def _pixels(a: np.ndarray, b: np.ndarray) -> int:
    return pixel_difference_count(a, b, DEFAULT_PIXEL_THRESHOLD)


def _table_mask(image: np.ndarray) -> np.ndarray:
    table = np.round(255 * np.array(TABLE_RGBA[:3]))
    return np.abs(image.astype(float) - table).max(axis=-1) < 6


def test_noslip_while_closing_keeps_more_of_a_skew() -> None:
    """MuJoCo's friction creep turns a squeezed, skewed cylinder into line; a converged noslip
    while closing keeps most of the skew (the cell's default keeps under half)."""
    held = {}
    for name, physics in {
        "cell": PhysicsConfig(),
        "converged": CONVERGED,
    }.items():
        world = PickingWorld(WorldConfig(physics=physics))
        world.reset(seed=100, n_objects=1)
        pose = world.optimum_grasps()[0]
        held[name] = world.grasp(pose.x, pose.y, pose.theta + math.radians(5.0))
    assert held["cell"].held_angle_error_deg < 2.5 < 4.0 < held["converged"].held_angle_error_deg


def test_an_end_grasp_hangs_turned_into_line_unless_the_pads_resist_spin() -> None:
    """At an end design a skewed cylinder touches each pad at one point, and with point
    contacts it swings about the line through them as it hangs: it ends turned into line with
    the jaws, rolled about its own axis; as held it is straight in the object's plane (a round
    object's roll is no misalignment), so camera 2 cannot show the commanded skew there.
    Soft-finger pads resist that spin and keep most of the skew through the lift."""
    held = {}
    for contact in get_args(PadContact):
        gripper = GripperConfig(pad_contact=contact)
        world = PickingWorld(WorldConfig(optimum="right", physics=CONVERGED, gripper=gripper))
        world.reset(seed=100, n_objects=1)
        pose = world.optimum_grasps()[0]
        held[contact] = world.grasp(pose.x, pose.y, pose.theta + math.radians(20.0))
    for skewed in held.values():
        assert skewed.success and skewed.angle_error_deg == pytest.approx(20.0, abs=1e-6)
        assert skewed.held_position_error_cm < 1.0
    assert held["point"].held_angle_error_deg < 8.0 < held["soft_finger"].held_angle_error_deg


def test_the_oblique_picture_over_above_weighs_a_skew_above_an_offset_at_an_end() -> None:
    """At the left design with soft-finger pads (the end designs' world), the closing axis over
    the view from above shows a 5 deg skew about as a 0.5 cm offset inward; the oblique
    picture over the one from above shows the skew in both halves, clearly the larger
    (bench_skew_hold.py's `sight_soft_finger`, on one scene)."""
    ratio = {}
    gripper = GripperConfig(pad_contact="soft_finger")
    for view in ("closing_axis_and_above", "oblique_and_above"):
        scene = SceneConfig(side_view=view)
        config = WorldConfig(physics=CONVERGED, optimum="left", scene=scene, gripper=gripper)
        world = PickingWorld(config)
        design = _inward_image(world, 0.0, 0.0)
        skewed = min(_pixels(design, _inward_image(world, k, 0.0)) for k in (-5, 5))
        moved = _pixels(design, _inward_image(world, 0.0, 0.5))
        ratio[view] = skewed / moved
    assert ratio["closing_axis_and_above"] < 1.5 < 1.8 < ratio["oblique_and_above"], ratio


@pytest.mark.parametrize("view", ["oblique_and_above", "closing_axis_and_above"])
def test_looking_down_the_held_object_is_drawn_alone(view: SideView) -> None:
    """The same grasp alone and among 4 more cylinders: camera 2 looking down shows the
    table's clutter below the held object unless only the held object is drawn (thousands of
    pixels in the picture from above before); and the objects are drawn again after it."""
    world = PickingWorld(WorldConfig(physics=CONVERGED, scene=SceneConfig(side_view=view)))
    pictures = side_view_pictures(view)
    groups = world.model.geom_group.copy()
    for scene in (301, 303):
        images = []
        for n_objects in (1, 5):
            world.reset(seed=scene, n_objects=n_objects)
            pose = world.optimum_grasps()[0]
            outcome = world.grasp(pose.x, pose.y, pose.theta)
            assert outcome.success
            images.append(outcome.side)
        counts = picture_difference_counts(*images, DEFAULT_PIXEL_THRESHOLD, pictures)
        assert counts.max() <= 20, (scene, counts)
    assert np.array_equal(world.model.geom_group, groups)  # camera 1 still draws them all
