"""Config validation: a bad value is a one-line ConfigError that names the field."""

import pytest

from siamgrasp.errors import ConfigError
from siamgrasp.sim import GripperConfig, PhysicsConfig, SceneConfig, WorldConfig
from siamgrasp.sim.objects import KINDS


def _message(excinfo: pytest.ExceptionInfo[ConfigError]) -> str:
    text = str(excinfo.value)
    assert "\n" not in text
    return text


def test_unknown_object_is_rejected() -> None:
    with pytest.raises(ConfigError) as excinfo:
        WorldConfig(object="spoon")
    assert "WorldConfig.object" in _message(excinfo) and "'spoon'" in _message(excinfo)


def test_unknown_optimum_is_rejected() -> None:
    with pytest.raises(ConfigError) as excinfo:
        WorldConfig(object="pen", optimum="left")
    assert "WorldConfig.optimum" in _message(excinfo)


@pytest.mark.parametrize("opening", [-0.05, 0.0])
def test_non_positive_opening_is_rejected(opening: float) -> None:
    with pytest.raises(ConfigError) as excinfo:
        GripperConfig(opening=opening)
    assert "GripperConfig.opening must be > 0" in _message(excinfo)


def test_other_bad_values_are_rejected() -> None:
    with pytest.raises(ConfigError, match=r"PhysicsConfig\.close_steps"):
        PhysicsConfig(close_steps=0)
    with pytest.raises(ConfigError, match=r"SceneConfig\.workspace_half"):
        SceneConfig(workspace_half=0.3)
    with pytest.raises(ConfigError, match=r"WorldConfig\.image_size"):
        WorldConfig(image_size=10)
    with pytest.raises(ConfigError, match=r"WorldConfig\.max_objects"):
        WorldConfig(max_objects=0)
    with pytest.raises(ConfigError, match=r"GripperConfig\.success_width"):
        GripperConfig(opening=0.002)
    with pytest.raises(ConfigError, match=r"SceneConfig\.side_view"):
        SceneConfig(side_view="below")
    with pytest.raises(ConfigError, match=r"PhysicsConfig\.noslip_while_closing"):
        PhysicsConfig(noslip_while_closing=1)


def test_center_names_each_kind_default_design() -> None:
    for kind in KINDS.values():
        config = WorldConfig(object=kind.name)  # optimum defaults to "center"
        assert kind.design(config.optimum) == kind.designs[kind.default_design]
    cylinder = KINDS["cylinder"]
    assert cylinder.design("left").x == pytest.approx(-0.05)
    assert cylinder.design("right").x == pytest.approx(0.05)
