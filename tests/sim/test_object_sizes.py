"""Object sizes (`--world.sizes 0.7,1,1.3`): each object draws a scale factor and is its kind
at that size, designs included.

An object's size is read here from what the model holds in its slot (the radius of its
geoms), not from `size_of_slot`, and every optimum is checked against the kind's design
scaled by that size.
"""

import subprocess
import sys

import numpy as np
import pytest
from test_mixed_scenes import slots_drawn_by_seed

from siamgrasp.cli.config_bridge import parse_config
from siamgrasp.errors import ConfigError
from siamgrasp.pipeline.collect import CollectOptions
from siamgrasp.sim import GripperConfig, PickingWorld, WorldConfig
from siamgrasp.sim.config import kind_of_slot, size_of_slot
from siamgrasp.sim.objects import KINDS, scaled
from siamgrasp.sim.scene_xml import build_scene_xml

# The cylinders, 2-4 cm across and 12-22 cm long: the 3 x 17 cm dowel at 0.7 to 1.3.
SIZES = "0.7,1,1.3"
SMALLEST, LARGEST = 0.7, 1.3
CYLINDER = KINDS["cylinder"]
RADIUS = CYLINDER.parts[0].size[0]  # the dowel as built (m)


@pytest.fixture(scope="module")
def sized_world() -> PickingWorld:
    return PickingWorld(WorldConfig(sizes=SIZES, optimum="left"))


def _body(world: PickingWorld, slot: int) -> int:
    return world.model.body(f"obj{slot}").id


def _scale_in_model(world: PickingWorld, slot: int) -> float:
    """The size the model holds in a cylinder slot: its geoms' radius against the dowel's."""
    geoms = np.flatnonzero(world.model.geom_bodyid == _body(world, slot))
    (radius,) = set(world.model.geom_size[geoms, 0].round(9).tolist())
    return radius / RADIUS


def _expected_optimum(world: PickingWorld, slot: int, scale: float) -> tuple[float, float]:
    """The table point of the kind's design scaled by `scale`, from the body's pose."""
    design = KINDS[kind_of_slot(world.config, slot)].design(world.config.optimum)
    b = _body(world, slot)
    rot = world.data.xmat[b].reshape(3, 3)[:2, :2]
    point = world.data.xpos[b][:2] + rot @ (scale * np.array([design.x, design.y]))
    return float(point[0]), float(point[1])


def test_a_scaled_kind_scales_every_length_about_its_centre() -> None:
    small = scaled(CYLINDER, SMALLEST)
    assert scaled(CYLINDER, 1.0) is CYLINDER  # the default builds nothing new
    assert small.scale == SMALLEST and small.name == "cylinder"
    for part, built in zip(small.parts, CYLINDER.parts, strict=True):
        assert part.size == pytest.approx([SMALLEST * v for v in built.size])
        assert part.pos == pytest.approx([SMALLEST * v for v in built.pos])
        assert part.density == built.density
    (rect,) = small.footprint
    assert (rect.cx, rect.cy, rect.hx, rect.hy) == pytest.approx((0, 0, 0.0595, 0.0105))
    # "left" lies 5 cm x scale toward the unmarked end; the closing axis stays across.
    assert small.design("left").x == pytest.approx(-0.035)
    assert small.design("center").x == 0.0
    assert small.design("left").axis_yaw == CYLINDER.design("left").axis_yaw
    spoon = scaled(KINDS["ycb_spoon"], LARGEST)
    for part, built in zip(spoon.parts, KINDS["ycb_spoon"].parts, strict=True):
        assert np.array(part.vertices) == pytest.approx(LARGEST * np.array(built.vertices))


def test_the_slots_come_in_blocks_per_kind_and_size(sized_world) -> None:
    config = sized_world.config
    n = config.max_objects
    assert config.scales == (0.7, 1.0, 1.3) and config.n_slots == 3 * n
    in_model = [_scale_in_model(sized_world, i) for i in range(config.n_slots)]
    assert in_model == pytest.approx([0.7] * n + [1.0] * n + [1.3] * n)
    assert in_model == pytest.approx([size_of_slot(config, i) for i in range(config.n_slots)])
    # Mass follows from the density: scale cubed.
    mass = sized_world.model.body_mass
    for slot, scale in ((0, 0.7), (2 * n, 1.3)):
        assert mass[_body(sized_world, slot)] == pytest.approx(
            scale**3 * mass[_body(sized_world, n)]
        )
    mix = WorldConfig(object="ladle,rice_paddle", sizes="0.8,1.2")
    layout = [(kind_of_slot(mix, i), size_of_slot(mix, i)) for i in range(0, mix.n_slots, n)]
    assert layout == [("ladle", 0.8), ("ladle", 1.2), ("rice_paddle", 0.8), ("rice_paddle", 1.2)]
    assert kind_of_slot(mix, -1) is None and size_of_slot(mix, -1) is None


def test_the_default_world_is_built_as_before() -> None:
    """One size, 1: the objects as built, one block per kind, the same model as when the
    cell had no sizes (its XML does not depend on `sizes` being there)."""
    default = WorldConfig()
    assert default.scales == (1.0,) and default.n_slots == default.max_objects
    assert build_scene_xml(default) == build_scene_xml(WorldConfig(sizes="1.0"))
    assert "size0_" not in build_scene_xml(WorldConfig(object="ycb_marker"))
    assert "size1_hull0" in build_scene_xml(WorldConfig(object="ycb_marker", sizes="1,0.9"))


def test_each_size_settles_on_the_table(sized_world) -> None:
    world, config = sized_world, sized_world.config
    seen = set()
    for seed in range(4):
        world.reset(seed=seed, n_objects=5)
        for slot in world.object_indices_left:
            pos = world.data.xpos[_body(world, slot)]
            assert max(abs(pos[0]), abs(pos[1])) < config.scene.view_extent / 2
            assert abs(pos[2]) < 0.002  # lying on its side: the body frame is on the table
            x_axis_z = world.data.xmat[_body(world, slot)][6]
            assert abs(x_axis_z) < 0.02  # flat
            d = world.model.jnt_dofadr[world.model.joint(f"obj{slot}_free").id]
            assert np.abs(world.data.qvel[d : d + 6]).max() <= config.physics.settle_speed
            seen.add(round(_scale_in_model(world, slot), 6))
    assert seen == {0.7, 1.0, 1.3}


@pytest.mark.parametrize("optimum", ["center", "left"])
@pytest.mark.parametrize("scale", [SMALLEST, LARGEST])
def test_the_oracle_grasp_meets_condition_1_at_the_smallest_and_largest(scale, optimum) -> None:
    world = PickingWorld(WorldConfig(sizes=f"{scale:g}", optimum=optimum))
    for seed in range(2):
        world.reset(seed=seed, n_objects=2)
        slot = world.object_indices_left[0]
        assert _scale_in_model(world, slot) == pytest.approx(scale)
        optimum_pose = world.optimum_grasps()[0]
        expected = _expected_optimum(world, slot, scale)
        assert (optimum_pose.x, optimum_pose.y) == pytest.approx(expected, abs=1e-9)
        outcome = world.grasp(*optimum_pose)
        assert outcome.success and outcome.strict and outcome.object_index == slot, outcome
        # As held, against the scaled design point: the unscaled "left" lies 1.5 cm away.
        assert outcome.held_position_error_cm < 0.25, (seed, outcome)


@pytest.mark.parametrize("seed", [1, 2, 4])
def test_a_scene_of_several_sizes_measures_each_against_its_own(sized_world, seed) -> None:
    world = sized_world
    world.reset(seed=seed, n_objects=4)
    sizes = []
    while world.n_objects_left:
        slot = world.object_indices_left[0]
        scale = _scale_in_model(world, slot)
        assert size_of_slot(world.config, slot) == pytest.approx(scale)  # the index tells
        optimum = world.optimum_grasps()[0]
        assert (optimum.x, optimum.y) == pytest.approx(_expected_optimum(world, slot, scale))
        # (cm; a cylinder rests tilted by a few mrad, which the table-plane offset ignores)
        assert world.offset_from_design(optimum.x, optimum.y)[0] == pytest.approx((0, 0), abs=1e-4)
        outcome = world.grasp(*optimum)
        assert outcome.success and outcome.strict and outcome.object_index == slot
        assert outcome.held_position_error_cm < 0.25, (seed, slot, outcome)
        sizes.append(round(scale, 6))
    assert len(set(sizes)) > 1, sizes  # these seeds each draw more than one size


def test_the_sizes_are_drawn_from_the_seed(sized_world) -> None:
    drawn = slots_drawn_by_seed(sized_world, 8)
    assert len(set(drawn)) > 3
    with pytest.raises(ConfigError, match="design_of"):
        _ = sized_world.design


@pytest.mark.parametrize(
    ("sizes", "message"),
    [
        ("0", "comma list of distinct scale factors > 0"),
        ("-1", "'-1'"),
        ("nan", "'nan'"),
        ("inf", "'inf'"),
        ("1,x", "'1,x'"),
        ("", "got ''"),
        ("0.8,0.8", "distinct"),
        ("2.7", "the cylinder at 2.7 is 0.081 m wide at its grasp: the gripper opens 0.08 m"),
        ("0.1", "the cylinder at 0.1 is 0.003 m wide at its grasp: success needs a gap"),
    ],
)
def test_bad_sizes_are_one_line_config_errors(sizes, message) -> None:
    with pytest.raises(ConfigError) as caught:
        WorldConfig(sizes=sizes)
    text = str(caught.value)
    assert "\n" not in text and text.startswith("WorldConfig.sizes") and message in text, text
    with pytest.raises(ConfigError) as parsed:
        parse_config(CollectOptions, ["--world.sizes", sizes])
    assert str(parsed.value) == text


def test_every_kind_of_a_mix_must_take_every_size() -> None:
    """The YCB scissors are ~76 mm wide under the pads (of their 80 mm opening): 1.1 is too
    wide for them, though not for the marker."""
    assert WorldConfig(object="ycb_marker", sizes="1.1").scales == (1.1,)
    with pytest.raises(ConfigError, match=r"the ycb_scissors at 1\.1 is 0\.082"):
        WorldConfig(object="ycb_marker,ycb_scissors", sizes="1,1.1")


def test_a_size_camera_1_cannot_see_whole_is_refused() -> None:
    wide = GripperConfig(opening=0.2)
    assert WorldConfig(gripper=wide, sizes="2.7").scales == (2.7,)
    with pytest.raises(
        ConfigError, match=r"the cylinder at 3 reaches 0\.2\d* m .* camera 1 sees 0\.24 m"
    ):
        WorldConfig(gripper=wide, sizes="3")


def test_the_command_line_refuses_a_bad_size_with_exit_2(tmp_path) -> None:
    command = [sys.executable, "-m", "siamgrasp.cli", "collect", "--root", str(tmp_path)]
    result = subprocess.run(
        [*command, "--episodes", "1", "--world.sizes", "0.8,3"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "WorldConfig.sizes: the cylinder at 3" in lines[0], lines
