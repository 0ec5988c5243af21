"""benchmarks/common.py: the cell options name the worlds the records were measured in, a
bad value is one line and exit 2, a recorded cell reads back as it was made, and a per-run
record keeps the runs gathered before."""

import argparse
import dataclasses
import json

import pytest

from benchmarks.common import (
    add_world_options,
    from_tests,
    noslip_world,
    with_view,
    world_from_options,
    world_of_record,
    world_settings,
    write_run_record,
)
from siamgrasp.errors import SiamgraspError
from siamgrasp.pipeline.stage import config_dict
from siamgrasp.sim import WorldConfig
from siamgrasp.worlds import CONVERGED_NOSLIP_ITERATIONS, in_world


def _world(*argv: str, default: str = "soft_two_views") -> WorldConfig:
    parser = argparse.ArgumentParser(prog="bench")
    add_world_options(parser, default)
    return world_from_options(parser, parser.parse_args(argv))


def test_the_default_options_are_the_named_world() -> None:
    assert _world() == in_world(WorldConfig(), "soft_two_views")
    assert _world(default="point_one_view") == WorldConfig()  # the config classes' defaults


def test_view_and_noslip_lay_over_the_named_world() -> None:
    """Point contacts with the converged noslip and an oblique-and-above camera 2: a cell the
    teaching-rule investigation measured, which no named world is."""
    world = _world(
        "--world",
        "point_two_views",
        "--side-view",
        "oblique_and_above",
        "--noslip-iterations",
        str(CONVERGED_NOSLIP_ITERATIONS),
    )
    assert world.gripper.pad_contact == "point"
    assert world.scene.side_view == "oblique_and_above"
    assert (world.physics.noslip_iterations, world.physics.noslip_while_closing) == (30, True)
    assert world_settings("point_two_views", world) == {
        "world": "point_two_views",
        "side_view": "oblique_and_above",
        "pad_contact": "point",
        "noslip_iterations": 30,
        "noslip_while_closing": True,
    }
    # Soft-finger pads with the converged noslip are soft_one_view (bench_skew_hold's).
    point = WorldConfig()
    soft = dataclasses.replace(point.gripper, pad_contact="soft_finger")
    soft_world = noslip_world(dataclasses.replace(point, gripper=soft), CONVERGED_NOSLIP_ITERATIONS)
    assert in_world(point, "soft_one_view") == soft_world
    two_views = in_world(point, "soft_two_views")
    assert _world("--side-view", "oblique") == with_view(two_views, "oblique")


def test_a_bad_value_is_one_line_and_exit_2(capsys) -> None:
    with pytest.raises(SystemExit) as stopped:
        _world("--noslip-iterations", "-1")
    assert stopped.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error == "bench: error: PhysicsConfig.noslip_iterations must be an int >= 0, got -1"


def test_a_recorded_cell_reads_back_as_it_was_made() -> None:
    world = _world("--world", "point_two_views", "--side-view", "above", "--noslip-iterations", "7")
    world = dataclasses.replace(world, optimum="left", sizes="0.7,1")
    assert world_of_record(config_dict(world)) == world


def test_the_synthetic_images_of_the_tests_load_by_path() -> None:
    synthetic = from_tests("models/synthetic_side")
    assert synthetic.side_images.__module__ == "synthetic_side"
    assert from_tests("models/synthetic_side") is synthetic  # loaded once


def test_a_run_record_keeps_the_runs_gathered_before(tmp_path) -> None:
    out = tmp_path / "drift.json"
    write_run_record(out, {"cylinder-center/baseline/seed0": {"a": 1}, "cylinder-left/x": 2})
    merged = write_run_record(
        out, {"cylinder-right/baseline/seed0": {"a": 3}, "cylinder-left/x": 4}
    )
    on_disk = json.loads(out.read_text())
    assert on_disk == merged
    assert list(merged) == [
        "cylinder-center/baseline/seed0",
        "cylinder-left/x",
        "cylinder-right/baseline/seed0",
    ]
    assert merged["cylinder-left/x"] == 4  # a run in both is the new one
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drift.json"]  # no temporary left


def test_a_run_record_over_a_file_that_is_not_one_is_an_error(tmp_path) -> None:
    out = tmp_path / "drift.json"
    out.write_text("[1, 2]")
    with pytest.raises(SiamgraspError, match="not a per-run record"):
        write_run_record(out, {"run": 1})
    out.write_text("{broken")
    with pytest.raises(SiamgraspError, match="not a JSON record"):
        write_run_record(out, {"run": 1})
    assert out.read_text() == "{broken"  # left as it was
