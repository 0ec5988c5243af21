"""Sub-optimal pre-samples turned at the design (`PresampleConfig.suboptimal_skew_share`)."""

import math

import pytest

from siamgrasp.errors import ConfigError
from siamgrasp.pipeline.presample import PresampleConfig, make_presamples
from siamgrasp.pipeline.seeding import derive_seed
from siamgrasp.robot import wrap_half_turn
from siamgrasp.sim import PickingWorld, WorldConfig


def test_a_turned_sub_optimal_presample_is_at_the_design_and_turned_by_its_skew() -> None:
    world = PickingWorld(WorldConfig())
    plain = make_presamples(world, PresampleConfig(n_presamples=4), seed=0)
    mixed = make_presamples(
        world, PresampleConfig(n_presamples=4, suboptimal_skew_share=0.5), seed=0
    )
    assert [r.optimal for r in mixed] == [True, True, False, False]
    # Only the first sub-optimal one is turned; the others draw exactly what they drew before.
    for index in (0, 1, 3):
        assert mixed[index].pose == plain[index].pose
        assert mixed[index].extra == plain[index].extra == {}
    turned = mixed[2]
    world.reset_group(seed=derive_seed(0, "presample-scene", 2, 0), group=0)
    design = world.optimum_grasps()[0]
    skew = turned.extra["skew_deg"]
    assert 10.0 <= abs(skew) <= 30.0
    assert wrap_half_turn(turned.pose[2] - design.theta) == pytest.approx(math.radians(skew))
    assert abs(turned.offset_cm) < 1.5  # the optimum's placement noise, not 2-8 cm along
    assert math.dist(turned.pose[:2], (design.x, design.y)) == pytest.approx(
        abs(turned.offset_cm) / 100, abs=1e-6
    )
    assert abs(plain[2].offset_cm) >= 2.0  # moved along the object when not turned


@pytest.mark.parametrize(
    "settings",
    [
        {"suboptimal_skew_share": 1.5},
        {"suboptimal_skew_share": float("nan")},
        {"suboptimal_skew_min_deg": 20.0, "suboptimal_skew_max_deg": 10.0},
        {"suboptimal_skew_max_deg": 120.0},
    ],
)
def test_bad_skew_settings_are_config_errors(settings: dict) -> None:
    with pytest.raises(ConfigError, match="suboptimal_skew"):
        PresampleConfig(**settings)
