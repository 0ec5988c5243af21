"""The `presample`, `collect` and `versions` stages end to end, through the real CLI."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore, TrialJournal, content_hash, read_trials

COLLECT = ["collect", "--episodes", "2", "--n_obj", "2", "--max_attempts", "12"]


def cli(*args: str) -> int:
    return main(list(args))


def versions_json(root: Path, capsys: pytest.CaptureFixture[str]) -> list[dict]:
    capsys.readouterr()
    assert cli("versions", "--root", str(root), "--json") == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


@pytest.fixture(scope="module")
def collected(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("run")
    assert cli(*COLLECT, "--root", str(root), "--seed", "3") == 0
    return root


def test_collected_dataset_round_trips_through_lerobot(collected: Path) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    version = RunStore(collected).latest("trials")
    records = read_trials(version.path)
    assert len({r.scene_index for r in records}) == 2
    assert any(r.success for r in records)
    dataset = LeRobotDataset("siamgrasp/trials", root=version.path)
    assert dataset.num_episodes == 2 and dataset.num_frames == len(records)
    for index, record in enumerate(records):
        frame = dataset[index]
        top = (frame["observation.images.top"].permute(1, 2, 0).numpy() * 255).round()
        assert np.array_equal(top.astype(np.uint8), record.image_top)
        assert np.allclose(frame["grasp.pose"].numpy(), record.pose, atol=1e-6)
        assert bool(frame["grasp.success"].item()) == record.success
        assert int(frame["episode_index"]) == record.scene_index
        if not record.success:
            assert not record.image_side.any()  # failures keep a blank image2


def test_same_seed_same_hash_other_seed_differs(collected: Path, tmp_path: Path) -> None:
    first = RunStore(collected).latest("trials").content_hash
    assert cli(*COLLECT, "--root", str(tmp_path / "a"), "--seed", "3") == 0
    assert cli(*COLLECT, "--root", str(tmp_path / "b"), "--seed", "4") == 0
    assert RunStore(tmp_path / "a").latest("trials").content_hash == first
    assert RunStore(tmp_path / "b").latest("trials").content_hash != first


def test_rerun_reuses_identical_version_and_redo_rebuilds_it(
    collected: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = versions_json(collected, capsys)
    # --fresh: the same inputs as the first run (no base), so the same provenance key.
    assert cli(*COLLECT, "--root", str(collected), "--seed", "3", "--fresh") == 0
    assert "reusing" in capsys.readouterr().err  # logs go to stderr, results to stdout
    assert versions_json(collected, capsys) == before
    assert cli(*COLLECT, "--root", str(collected), "--seed", "3", "--fresh", "--redo") == 0
    after = versions_json(collected, capsys)
    assert len(after) == len(before) + 1
    assert after[-1]["content_hash"] == before[0]["content_hash"]


def test_collect_appends_to_the_latest_version(collected: Path, tmp_path: Path, capsys) -> None:
    root = tmp_path / "append"
    assert cli(*COLLECT, "--root", str(root), "--seed", "3") == 0
    assert (
        cli("collect", "--episodes", "1", "--n_obj", "1", "--root", str(root), "--seed", "5") == 0
    )
    listed = versions_json(root, capsys)
    assert [(v["name"], v["version"]) for v in listed] == [("trials", 1), ("trials", 2)]
    assert listed[1]["stage"] == "collect"
    assert listed[1]["inputs"][0]["content_hash"] == listed[0]["content_hash"]
    old = read_trials(Path(listed[0]["path"]))
    new = read_trials(Path(listed[1]["path"]))
    assert len(new) > len(old) and {r.scene_index for r in new} == {0, 1, 2}
    assert all(np.array_equal(a.image_top, b.image_top) for a, b in zip(old, new, strict=False))


def test_sigkill_mid_collection_then_rerun_loses_nothing(tmp_path: Path) -> None:
    args = ["collect", "--episodes", "3", "--n_obj", "3", "--max_attempts", "15", "--seed", "8"]
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    child = subprocess.Popen(
        [sys.executable, "-m", "siamgrasp.cli", *args, "--root", str(killed)],
        env=os.environ.copy(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    journaled = _wait_for_journal(killed, minimum=4, child=child)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert RunStore(killed).latest("trials") is None  # nothing was published half-way
    assert cli(*args, "--root", str(killed)) == 0
    assert cli(*args, "--root", str(clean)) == 0
    resumed = RunStore(killed).latest("trials")
    final = read_trials(resumed.path)
    keys = [(r.scene_index, r.trial_index) for r in final]
    assert len(keys) == len(set(keys))
    assert {(r.scene_index, r.trial_index) for r in journaled} <= set(keys)
    assert resumed.content_hash == RunStore(clean).latest("trials").content_hash
    assert content_hash(resumed.path) == resumed.content_hash
    assert not list((killed / "journal").glob("*"))  # the journal is gone once published


def _wait_for_journal(root: Path, minimum: int, child: subprocess.Popen) -> list:
    for _ in range(600):  # bounded: at most ~60 s
        journals = list((root / "journal").glob("*")) if (root / "journal").exists() else []
        if journals:
            records = TrialJournal(journals[0]).records()
            if len(records) >= minimum:
                return records
        assert child.poll() is None, child.stderr.read().decode()
        time.sleep(0.1)
    raise AssertionError("the child never journaled enough trials")


def test_missing_input_version_is_a_one_line_error(collected: Path, capsys) -> None:
    before = versions_json(collected, capsys)
    assert cli(*COLLECT, "--root", str(collected), "--input", "trials@9") == 2
    error = capsys.readouterr().err.strip()
    assert "trials" in error and "9" in error and "\n" not in error
    assert versions_json(collected, capsys) == before


def test_truncated_base_parquet_names_the_file(tmp_path: Path, capsys) -> None:
    root = tmp_path / "bad"
    assert cli(*COLLECT, "--root", str(root), "--seed", "1") == 0
    parquet = next(RunStore(root).latest("trials").path.glob("data/**/*.parquet"))
    parquet.chmod(0o644)
    parquet.write_bytes(parquet.read_bytes()[:200])
    before = versions_json(root, capsys)
    assert cli(*COLLECT, "--root", str(root), "--seed", "2") == 2
    error = capsys.readouterr().err.strip()
    assert parquet.name in error and "\n" not in error
    assert versions_json(root, capsys) == before


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--n_obj", "0"], "n_obj"),
        (["--world.object", "teapot"], "teapot"),
        (["--episodes", "0"], "episodes"),
    ],
)
def test_bad_config_is_a_one_line_error(tmp_path: Path, capsys, flags, message) -> None:
    args = ["collect", "--episodes", "1", "--root", str(tmp_path), *flags]
    assert cli(*args) == 2
    error = capsys.readouterr().err.strip()
    assert message in error and "\n" not in error
    assert not (tmp_path / "datasets").exists() or not any((tmp_path / "datasets").iterdir())


def test_presample_stage_makes_labelled_side_images(tmp_path: Path) -> None:
    from siamgrasp.datasets import read_presamples

    assert cli("presample", "--root", str(tmp_path), "--seed", "0", "--n_presamples", "6") == 0
    records = read_presamples(RunStore(tmp_path).latest("presamples").path)
    assert [r.optimal for r in records] == [True] * 3 + [False] * 3
    assert all(abs(r.offset_cm) < 1.0 for r in records[:3])
    assert all(abs(r.offset_cm) >= 2.0 for r in records[3:])
    assert all(r.image_side.shape == (300, 300, 3) and r.image_side.any() for r in records)


def test_versions_of_a_missing_run_directory_is_an_error(tmp_path: Path, capsys) -> None:
    assert cli("versions", "--root", str(tmp_path / "nowhere")) == 2
    assert "no run directory" in capsys.readouterr().err


def test_rerunning_a_completed_collect_is_a_no_op(tmp_path: Path, capsys) -> None:
    """A crash just after the publish looks like success to nobody: the re-run must not
    append a second set of scenes."""
    args = [*COLLECT, "--root", str(tmp_path), "--seed", "3"]
    assert cli(*args) == 0
    first = RunStore(tmp_path).latest("trials")
    capsys.readouterr()
    assert cli(*args) == 0
    assert "nothing to do" in capsys.readouterr().err
    assert [v.ref for v in RunStore(tmp_path).versions()] == [first.ref]
    assert cli(*args, "--redo") == 0  # rebuilt from the same base: the same content
    assert RunStore(tmp_path).latest("trials").content_hash == first.content_hash
    assert cli(*args[:-1], "4") == 0  # another seed appends
    assert len(read_trials(RunStore(tmp_path).latest("trials").path)) > len(read_trials(first.path))


class ProtocolOnlyRobot:
    """Exactly `GraspingRobot`'s members, delegating to the simulator: all a real arm offers."""

    def __init__(self, config) -> None:
        from siamgrasp.sim import PickingWorld

        self._world = PickingWorld(config)

    def reset(self, seed: int, n_objects: int):
        return self._world.reset(seed=seed, n_objects=n_objects)

    def observe(self):
        return self._world.observe()

    def grasp(self, x: float, y: float, theta: float):
        return self._world.grasp(x, y, theta)

    @property
    def camera(self):
        return self._world.camera

    @property
    def workspace(self):
        return self._world.workspace

    @property
    def n_objects_left(self) -> int:
        return self._world.n_objects_left


def test_collect_runs_on_any_grasping_robot(collected: Path, tmp_path: Path) -> None:
    """A stage handed a robot uses only the protocol: the same trials as the simulator."""
    from siamgrasp.pipeline.collect import CollectConfig, collect
    from siamgrasp.pipeline.random_policy import RandomPolicyConfig
    from siamgrasp.robot import GraspingRobot
    from siamgrasp.sim import WorldConfig
    from siamgrasp.worlds import DEFAULT_WORLD, in_world

    config = CollectConfig(n_obj=2, max_attempts=12)
    world = in_world(WorldConfig(), DEFAULT_WORLD)  # the world the command collected in
    robot = ProtocolOnlyRobot(world)
    assert isinstance(robot, GraspingRobot)
    cell = {"world": world, "policy": RandomPolicyConfig()}
    result = collect(
        RunStore(tmp_path), episodes=2, seed=3, config=config, **cell, make_robot=ProtocolOnlyRobot
    )
    assert result.version.content_hash == RunStore(collected).latest("trials").content_hash
