"""Mixed scenes: several kinds on the table together (`--world.object ladle,rice_paddle`).

Each object is told apart by its slot (`kind_of_slot`) and checked here against what the
model itself holds in that slot (its mass), and measured against its own kind's design.
"""

import itertools
import math

import numpy as np
import pytest

from siamgrasp.cli.config_bridge import parse_config
from siamgrasp.errors import ConfigError
from siamgrasp.pipeline.collect import CollectOptions
from siamgrasp.sim import OBJECT_KINDS, PickingWorld, WorldConfig
from siamgrasp.sim.config import kind_of_slot
from siamgrasp.sim.objects import KINDS, clearance_rect
from siamgrasp.sim.sampling import _conflict, _fits, _shape, sample_placements

MIX = "ladle,rice_paddle"
MIX_SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def mixed_world() -> PickingWorld:
    return PickingWorld(WorldConfig(object=MIX))


def _body(world: PickingWorld, slot: int) -> int:
    return world.model.body(f"obj{slot}").id


@pytest.fixture(scope="module")
def mass_of_kind() -> dict[str, float]:
    """Each kind's body mass as a cell of that kind alone builds it."""
    return {kind: _slot_mass(PickingWorld(WorldConfig(object=kind)), 0) for kind in MIX.split(",")}


def _slot_mass(world: PickingWorld, slot: int) -> float:
    return float(world.model.body_mass[_body(world, slot)])


def _kind_in_model(world: PickingWorld, slot: int, mass_of_kind: dict[str, float]) -> str:
    """The kind the model holds in a slot, from its mass (not from `kind_of_slot`)."""
    mass = _slot_mass(world, slot)
    (kind,) = [k for k, m in mass_of_kind.items() if math.isclose(m, mass, rel_tol=1e-9)]
    return kind


def test_slots_come_in_blocks_of_max_objects_per_kind(mixed_world, mass_of_kind) -> None:
    config = mixed_world.config
    assert config.kinds == ("ladle", "rice_paddle") and config.n_slots == 2 * config.max_objects
    assert mass_of_kind["ladle"] != pytest.approx(mass_of_kind["rice_paddle"])
    in_model = [_kind_in_model(mixed_world, i, mass_of_kind) for i in range(config.n_slots)]
    assert in_model == ["ladle"] * config.max_objects + ["rice_paddle"] * config.max_objects
    assert in_model == [kind_of_slot(config, i) for i in range(config.n_slots)]
    expected = [None, "ladle", "ladle", "ladle", "rice_paddle", "rice_paddle"]
    assert [kind_of_slot(config, i) for i in (-1, 0, 1, 4, 5, 9)] == expected
    with pytest.raises(ValueError, match="outside"):
        kind_of_slot(config, config.n_slots)


def test_a_mixed_scene_settles_holding_both_kinds(mixed_world, mass_of_kind) -> None:
    world, config = mixed_world, mixed_world.config
    obs = world.reset(seed=1, n_objects=5)
    slots = world.object_indices_left
    assert obs.n_objects == 5 and len(set(slots)) == 5
    kinds = [_kind_in_model(world, i, mass_of_kind) for i in slots]
    assert sorted(set(kinds)) == ["ladle", "rice_paddle"], kinds
    assert kinds == [kind_of_slot(config, i) for i in slots]
    for i in range(config.n_slots):
        pos = world.data.xpos[_body(world, i)]
        if i in slots:  # on the table, at rest
            assert (
                max(abs(pos[0]), abs(pos[1])) < config.scene.view_extent / 2 and abs(pos[2]) < 0.002
            )
            d = world.model.jnt_dofadr[world.model.joint(f"obj{i}_free").id]
            assert np.abs(world.data.qvel[d : d + 6]).max() <= config.physics.settle_speed
        else:  # parked below the table
            assert pos[2] < -40.0


def slots_drawn_by_seed(world: PickingWorld, seeds: int) -> list[tuple[int, ...]]:
    """The slots each seed's 3-object scene fills; checks seed 5 draws them again."""
    drawn = []
    for seed in range(seeds):
        world.reset(seed=seed, n_objects=3)
        drawn.append(tuple(world.object_indices_left))
    world.reset(seed=5, n_objects=3)
    assert tuple(world.object_indices_left) == drawn[5]  # deterministic
    return drawn


def test_mixed_scenes_draw_their_kinds_from_the_seed(mixed_world) -> None:
    drawn = slots_drawn_by_seed(mixed_world, 12)
    kinds = {kind_of_slot(mixed_world.config, i) for slots in drawn for i in slots}
    assert kinds == {"ladle", "rice_paddle"}
    assert len(set(drawn)) > 3  # the draw depends on the seed


def test_placements_keep_each_kind_outline() -> None:
    """A pen placed first, then ladles: every object keeps clear of the others by its own
    kind's footprint and finger clearance (not the first object's)."""
    config = WorldConfig(object="pen,ladle")
    objects = [(KINDS["pen"], "default")] + [(KINDS["ladle"], "default")] * 4
    shapes = [
        _shape(k, clearance_rect(k, d, config.gripper), config.scene.spacing) for k, d in objects
    ]
    for seed in range(20):
        places = sample_placements(np.random.default_rng(seed), objects, config)
        assert len(places) == len(objects)
        for i, j in itertools.combinations(range(len(objects)), 2):
            assert not _conflict(shapes[i], places[i], shapes[j], places[j]), (seed, i, j)
            assert not _conflict(shapes[j], places[j], shapes[i], places[i]), (seed, i, j)
        for shape, place in zip(shapes, places, strict=True):
            assert _fits(shape, place, [], config)  # inside camera 1's view


def _expected_optimum(world: PickingWorld, slot: int) -> tuple[float, float]:
    """The table point of the slot's own kind's default design, from the body's pose."""
    design = KINDS[kind_of_slot(world.config, slot)].design("center")
    b = _body(world, slot)
    rot = world.data.xmat[b].reshape(3, 3)[:2, :2]
    point = world.data.xpos[b][:2] + rot @ np.array([design.x, design.y])
    return float(point[0]), float(point[1])


@pytest.mark.parametrize("seed", MIX_SEEDS)
def test_each_oracle_grasp_meets_condition_1_against_its_own_kind(mixed_world, seed) -> None:
    world = mixed_world
    world.reset(seed=seed, n_objects=4)
    seen = set()
    while world.n_objects_left:
        slot = world.object_indices_left[0]
        optimum = world.optimum_grasps()[0]
        assert (optimum.x, optimum.y) == pytest.approx(_expected_optimum(world, slot), abs=1e-9)
        assert world.offset_from_design(optimum.x, optimum.y)[0] == pytest.approx((0, 0), abs=1e-6)
        outcome = world.grasp(*optimum)
        assert outcome.success and outcome.strict and outcome.object_index == slot
        # As held, against its own kind's design point: the two designs lie 5 mm apart.
        assert outcome.held_position_error_cm < 0.25, (seed, slot, outcome)
        assert slot not in world.object_indices_left
        seen.add(kind_of_slot(world.config, slot))
    assert seen  # at least one kind grasped in every scene


def test_a_mixed_scene_has_one_design_per_kind(mixed_world) -> None:
    assert mixed_world.design_of(0) == KINDS["ladle"].design("center")
    assert mixed_world.design_of(7) == KINDS["rice_paddle"].design("center")
    with pytest.raises(ConfigError, match="design_of"):
        _ = mixed_world.design


def test_the_mixed_scene_file_holds_every_slot(mixed_world) -> None:
    import mujoco

    mixed_world.reset(seed=1, n_objects=5)
    model = mujoco.MjModel.from_xml_string(mixed_world.scene_mjcf())
    assert model.nbody == mixed_world.model.nbody and model.nkey == 1
    assert all(model.body(f"obj{i}") for i in range(mixed_world.config.n_slots))


def test_a_single_kind_cell_is_built_as_before() -> None:
    """One kind: `max_objects` slots, its mesh names unprefixed; a mix reuses each kind's cell
    block for block (same compiled bodies and geoms)."""
    default = PickingWorld(WorldConfig())
    cylinder = PickingWorld(WorldConfig(object="cylinder"))
    n = default.config.max_objects
    assert default.config.n_slots == n
    names = [default.model.body(i).name for i in range(default.model.nbody)]
    assert [x for x in names if x.startswith("obj")] == [f"obj{i}" for i in range(n)]
    for field in ("body_pos", "body_mass", "body_inertia", "geom_size", "geom_pos", "geom_rgba"):
        assert np.array_equal(getattr(default.model, field), getattr(cylinder.model, field))
    marker = PickingWorld(WorldConfig(object="ycb_marker"))
    assert marker.model.mesh(0).name == "hull0"  # as the one-kind cell always named it
    mix = PickingWorld(WorldConfig(object="ycb_marker,ycb_spoon,ladle"))
    meshes = [mix.model.mesh(i).name for i in range(mix.model.nmesh)]
    assert len(set(meshes)) == len(meshes) == 2 * marker.model.nmesh
    singles = {k: PickingWorld(WorldConfig(object=k)) for k in mix.config.kinds}
    for slot in range(mix.config.n_slots):
        single = singles[kind_of_slot(mix.config, slot)]
        a, b = _geoms(mix, slot), _geoms(single, slot % n)
        assert np.array_equal(mix.model.geom_size[a], single.model.geom_size[b])
        assert np.array_equal(mix.model.geom_type[a], single.model.geom_type[b])
        assert mix.model.body_mass[_body(mix, slot)] == single.model.body_mass[_body(single, 0)]


def _geoms(world: PickingWorld, slot: int) -> np.ndarray:
    return np.flatnonzero(world.model.geom_bodyid == _body(world, slot))


@pytest.mark.parametrize(
    ("value", "optimum", "message"),
    [
        ("teapot", "center", "WorldConfig.object must be one of"),
        ("ladle,teapot", "center", "'ladle,teapot'"),
        ("ladle,ladle", "center", "distinct"),
        ("ladle,", "center", "WorldConfig.object"),
        (MIX, "left", "WorldConfig.optimum must be 'center'"),
        (MIX, "default", "for a mix of kinds"),
    ],
)
def test_bad_mixes_are_one_line_config_errors(value, optimum, message) -> None:
    with pytest.raises(ConfigError, match=message) as caught:
        WorldConfig(object=value, optimum=optimum)
    text = str(caught.value)
    assert "\n" not in text
    if "object" in message or value != MIX:
        assert all(repr(kind) in text for kind in OBJECT_KINDS)  # the valid kinds are listed
    args = ["--world.object", value, "--world.optimum", optimum]
    with pytest.raises(ConfigError, match=message):
        parse_config(CollectOptions, args)


def test_the_mix_spelling_parses_to_one_field() -> None:
    config = parse_config(CollectOptions, ["--world.object", MIX])
    assert config.world.object == MIX and config.world.kinds == ("ladle", "rice_paddle")
