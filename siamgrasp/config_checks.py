"""Small validators used by every config dataclass's `__post_init__`.

Each raises `ConfigError` with a one-line message naming the field, so a broken value is
reported the same way everywhere.
"""

import dataclasses
from collections.abc import Iterable
from typing import Any

from siamgrasp.errors import ConfigError

# Field metadata of a setting added after runs were recorded: at its default it is left out
# of provenance (pipeline.stage.config_dict), so the keys of those runs still match.
OMIT_IF_DEFAULT = {"omit_if_default": True}


def omit_if(value: Any) -> dict[str, Any]:
    """Field metadata of a setting added after runs were recorded whose records mean `value`,
    not the new default: left out of a record when it holds `value`, and read as `value`
    where a record lacks it (`with_omitted`)."""
    return {"omit_if": value}


def as_recorded(value: Any) -> Any:
    """A config as provenance and checkpoints record it: `dataclasses.asdict`, leaving out
    the OMIT_IF_DEFAULT fields that hold their default and the `omit_if` fields that hold
    their value."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: as_recorded(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if not _left_out(f, getattr(value, f.name))
        }
    if isinstance(value, list | tuple):
        return type(value)(as_recorded(item) for item in value)
    if isinstance(value, dict):
        return {key: as_recorded(item) for key, item in value.items()}
    return value


def with_omitted(cls: type, record: dict[str, Any]) -> dict[str, Any]:
    """A record of config class `cls` with the `omit_if` fields it leaves out put back."""
    omitted = {
        f.name: f.metadata["omit_if"]
        for f in dataclasses.fields(cls)
        if "omit_if" in f.metadata and f.name not in record
    }
    return omitted | record


def _left_out(f: dataclasses.Field, value: Any) -> bool:
    if "omit_if" in f.metadata:
        return value == f.metadata["omit_if"]
    return bool(f.metadata.get("omit_if_default")) and value == f.default


def require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def positive(owner: str, name: str, value: float) -> None:
    require(_is_number(value) and value > 0, f"{owner}.{name} must be > 0, got {value!r}")


def positive_fields(config: object, names: Iterable[str]) -> None:
    """`positive` for each named field of `config`, whose class names the owner."""
    for name in names:
        positive(type(config).__name__, name, getattr(config, name))


def int_fields_at_least(config: object, low: int, names: Iterable[str]) -> None:
    """Each named field of `config` must be an int >= `low`."""
    for name in names:
        value = getattr(config, name)
        require(
            isinstance(value, int) and value >= low,
            f"{type(config).__name__}.{name} must be an int >= {low}, got {value!r}",
        )


def non_negative(owner: str, name: str, value: float) -> None:
    require(_is_number(value) and value >= 0, f"{owner}.{name} must be >= 0, got {value!r}")


def in_range(owner: str, name: str, value: float, low: float, high: float) -> None:
    require(
        _is_number(value) and low <= value <= high,
        f"{owner}.{name} must be in [{low}, {high}], got {value!r}",
    )


def one_of(owner: str, name: str, value: Any, choices: Iterable[Any]) -> None:
    options = list(choices)
    require(value in options, f"{owner}.{name} must be one of {options}, got {value!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and value == value
