"""Algorithm 1 end to end (`siamgrasp run --preset tiny`): artefacts, schedules, kill and resume."""

import dataclasses
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from rrd_reading import entity_rows

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore, read_presamples
from siamgrasp.datasets.features import BOX, TOP
from siamgrasp.datasets.layout import load_info
from siamgrasp.pipeline.run import detector_of_run, presample_config
from siamgrasp.pipeline.run_config import preset
from siamgrasp.pipeline.stage import config_dict
from siamgrasp.pipeline.train_ssd import TrainSSDConfig, uses_presamples
from siamgrasp.robot import GraspPose
from siamgrasp.sim import PickingWorld, WorldConfig

RUN = ["run", "--preset", "tiny", "--seed", "5"]


def final_hashes(root: Path) -> dict[str, str]:
    """The content hash of the latest version of every artifact name."""
    store = RunStore(root)
    names = (
        ("trials", "dataset"),
        ("eval", "dataset"),
        ("ssd", "checkpoint"),
        ("sn", "checkpoint"),
    )
    return {name: store.latest(name, kind).content_hash for name, kind in names}


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("run")
    assert main([*RUN, "--root", str(root)]) == 0
    return root


def test_run_chains_versions_by_provenance(finished: Path) -> None:
    store = RunStore(finished)
    trials = store.versions("trials")
    assert len(trials) >= 3
    for older, newer in itertools.pairwise(trials):
        assert any(i["name"] == "trials" and i["version"] == older.version for i in newer.inputs)
    ssd = store.versions("ssd", kind="checkpoint")
    assert len(ssd) == 3  # C[0..N-1], one per scene
    # Each continues the previous checkpoint; D1 holds the pre-samples (Algorithm 1, line 1).
    assert [i["name"] for i in ssd[1].inputs] == ["trials", "ssd", "presamples"]
    assert (ssd[-1].path / "weights.safetensors").is_file()
    assert store.latest("sn", kind="checkpoint") is not None


def test_run_metrics_have_both_conditions(finished: Path) -> None:
    events = _events(finished)
    evals = [e for e in events if e["event"] == "eval"]
    assert [e["ssd_iterations"] for e in evals] == [3, 6, 9]
    for event in evals:
        assert 0.0 <= event["cond1"] <= event["cond2"] <= 1.0
        assert set(event["per_setup"]) == {"1", "2", "3", "4", "5"}
    # Each scene's SSD training reports its loss, which Rerun's loss view plots.
    losses = [e["loss"] for e in events if e["event"] == "train"]
    assert len(losses) == 3 and all(math.isfinite(v) and v > 0 for v in losses)
    assert len(entity_rows(finished / "run.rrd", "/train/loss/ssd")) == 3
    assert (finished / "report" / "report.md").is_file()
    assert sorted(p.name for p in (finished / "images").glob("*.png"))


def test_pipelined_schedule_gives_the_same_versions(finished: Path, tmp_path: Path, capfd) -> None:
    """The pipelined schedule with 2 evaluation workers kept for the run (every evaluation
    after the first on workers that ran one before) against the sequential run in one
    process: the same versions and events."""
    capfd.readouterr()
    pipelined = ["--schedule", "pipelined", "--eval_workers", "2"]
    assert main([*RUN, "--root", str(tmp_path), *pipelined]) == 0
    assert final_hashes(tmp_path) == final_hashes(finished)
    # Each evaluation runs beside the next training there, yet the metrics read the same.
    assert _events(tmp_path) == _events(finished)
    # stdout holds the result alone: the final evaluation, as metrics.jsonl logged it. The
    # trainer process's log lines (file descriptor 1 there too) reach the command's stderr.
    written = capfd.readouterr()
    result = json.loads(written.out)
    assert "train-ssd: wrote ssd@v1" in written.err
    last_eval = [e for e in _events(finished) if e["event"] == "eval"][-1]
    assert result["eval"] == RunStore(tmp_path).latest("eval").ref
    assert (result["cond1"], result["cond2"]) == (last_eval["cond1"], last_eval["cond2"])


def test_killed_run_resumes_to_the_same_hashes(finished: Path, tmp_path: Path) -> None:
    command = [sys.executable, "-m", "siamgrasp.cli", *RUN, "--root", str(tmp_path)]
    child = subprocess.Popen(
        command, env=os.environ.copy(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    for _ in range(1200):  # bounded: at most ~120 s
        if len(RunStore(tmp_path).versions("trials")) >= 3:
            break
        assert child.poll() is None, child.stderr.read().decode()
        time.sleep(0.1)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert main([*RUN, "--root", str(tmp_path)]) == 0
    assert final_hashes(tmp_path) == final_hashes(finished)


def test_bad_preset_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    assert main(["run", "--preset", "huge", "--root", str(tmp_path)]) == 2
    assert "preset" in capsys.readouterr().err


def test_stage_provenance_keeps_the_layout_of_runs_made_before(finished: Path) -> None:
    """Each stage config holds only its own settings and is handed the shared parts; the
    provenance each stage records is the layout older run roots hold (same keys, so a run
    made before nesting the configs resumes by its provenance keys), plus the one key each
    of the pre-samples in D1 adds (a run without them records neither: test_presamples_join_d1)."""
    store = RunStore(finished)
    layouts = {
        ("presamples", "dataset"): {
            "n_presamples", "optimal_fraction", "optimal_jitter_cm", "angle_jitter_deg",
            "suboptimal_min_cm", "suboptimal_max_cm", "max_retries", "world", "record_image1",
        },
        ("trials", "dataset"): {"episodes", "n_obj", "n_trial", "max_attempts", "world", "policy"},
        ("ssd", "checkpoint"): {"iterations", "torch_threads", "method", "ssd", "with_presamples"},
        ("eval", "dataset"): {"trials_per_setup", "max_objects", "world", "policy"},
    }  # fmt: skip
    for (name, kind), keys in layouts.items():
        stage_version = next(v for v in store.versions(name, kind=kind) if v.stage != "rescore")
        assert set(stage_version.config) == keys, name
    collected = next(v for v in store.versions("trials") if v.stage == "collect")
    assert collected.config["world"]["object"] == "cylinder"
    # A setting added later is recorded only when it is set (the old keys stay the keys).
    assert "sizes" not in collected.config["world"]
    assert config_dict(WorldConfig(sizes="0.8,1"))["sizes"] == "0.8,1"
    assert collected.config["n_obj"] == 2  # the tiny preset's collect.n_obj


def _events(root: Path) -> list[dict]:
    return [json.loads(line) for line in (root / "metrics.jsonl").read_text().splitlines()]


def test_a_cosine_run_decays_to_zero_at_its_last_iteration() -> None:
    config = preset("tiny", ssd=preset("tiny").ssd.replace(lr_schedule="cosine"))
    assert detector_of_run(config).train.lr_horizon == config.n_env * config.train_ssd.iterations
    fixed = preset("tiny", ssd=config.ssd.replace(lr_horizon=5))
    assert detector_of_run(fixed).train.lr_horizon == 5  # a horizon given is kept
    assert detector_of_run(preset("tiny")) == preset("tiny").ssd  # constant: untouched


def test_presamples_join_d1(finished: Path, tmp_path: Path, capsys) -> None:
    """Algorithm 1, line 1: the pre-samples also hold camera 1's image and box, LeRobot opens
    them, every SSD checkpoint trained on them too, and camera 2's pictures (the SN's inputs)
    are those of a run without them (`--train_ssd.with_presamples false`, every run before)."""
    capsys.readouterr()
    assert main([*RUN, "--root", str(tmp_path), "--train_ssd.with_presamples", "false"]) == 0
    assert "pre-samples (total" not in capsys.readouterr().err
    store, plain = RunStore(finished), RunStore(tmp_path)
    version = store.latest("presamples")
    dataset = LeRobotDataset("siamgrasp/presamples", root=version.path)
    assert {TOP, BOX} <= set(dataset.features) and dataset.num_frames == 6
    assert version.config["record_image1"] is True
    shown, before = read_presamples(version.path), read_presamples(plain.latest("presamples").path)
    assert [r.pose for r in shown] == [r.pose for r in before]
    assert all(
        np.array_equal(a.image_side, b.image_side) for a, b in zip(shown, before, strict=True)
    )
    assert (
        before[0].image_top is None
        and TOP not in load_info(plain.latest("presamples").path)["features"]
    )
    world = PickingWorld(WorldConfig())
    for record in shown:
        assert record.image_top.shape == record.image_side.shape and record.image_top.any()
        assert record.box == pytest.approx(
            world.camera.grasp_box(GraspPose(*record.pose)), abs=1e-3
        )
    for checkpoint in store.versions("ssd", kind="checkpoint"):
        assert {
            "name": "presamples",
            "version": version.version,
            "content_hash": version.content_hash,
        } in checkpoint.inputs
    assert not any(
        "presamples" in {i["name"] for i in c.inputs} for c in plain.versions("ssd", "checkpoint")
    )
    # Without them the keys are those of every run made before (the fields left out).
    assert "record_image1" not in plain.latest("presamples").config
    assert "with_presamples" not in plain.latest("ssd", "checkpoint").config
    assert final_hashes(tmp_path)["ssd"] != final_hashes(finished)["ssd"]


def test_presamples_alone_are_d1_before_any_trial(tmp_path: Path, capsys) -> None:
    """Algorithm 1's D1 begins as d': on a root with pre-samples and no trials, train-ssd with
    the pre-samples in D1 trains on them alone; without them it still asks for trials."""
    root = ["--root", str(tmp_path)]
    assert main(["presample", *root, "--n_presamples", "6"]) == 0
    train = ["train-ssd", *root, "--iterations", "1", "--ssd.train.batch_size", "4"]
    capsys.readouterr()
    assert main([*train, "--with_presamples", "false"]) == 2
    assert "run `siamgrasp collect` first" in capsys.readouterr().err
    assert main(train) == 0
    assert "on 0 trials and 6 pre-samples" in capsys.readouterr().err
    (checkpoint,) = RunStore(tmp_path).versions("ssd", kind="checkpoint")
    assert [i["name"] for i in checkpoint.inputs] == ["presamples"]


def test_d1_can_begin_as_the_optimum_presamples_alone(tmp_path: Path, capsys) -> None:
    """The other reading of line 1 (`presamples_in_d1 optimum`): D1 holds only the pre-samples
    at the optimum, for either method; the key is recorded only when it is set."""
    root = ["--root", str(tmp_path)]
    assert main(["presample", *root, "--n_presamples", "6"]) == 0
    optimum = sum(r.optimal for r in read_presamples(RunStore(tmp_path).latest("presamples").path))
    assert 0 < optimum < 6
    train = ["train-ssd", *root, "--iterations", "1", "--ssd.train.batch_size", "4"]
    capsys.readouterr()
    assert main([*train, "--method", "baseline", "--presamples_in_d1", "optimum"]) == 0
    assert f"on 0 trials and {optimum} pre-samples" in capsys.readouterr().err
    assert main([*train, "--method", "baseline"]) == 0
    assert "on 0 trials and 6 pre-samples" in capsys.readouterr().err
    kept, every = RunStore(tmp_path).versions("ssd", kind="checkpoint")
    assert kept.config["presamples_in_d1"] == "optimum"
    assert "presamples_in_d1" not in every.config
    assert main([*train, "--presamples_in_d1", "some"]) == 2
    assert "presamples_in_d1" in capsys.readouterr().err


def test_both_methods_begin_d1_with_the_presamples_unless_switched_off() -> None:
    for method in ("proposed", "baseline"):
        config = preset("tiny", method=method)
        assert uses_presamples(config.train_ssd)
        assert presample_config(config).record_image1  # camera 1 is recorded for D1
        off = dataclasses.replace(config, train_ssd=TrainSSDConfig(with_presamples=False))
        assert not uses_presamples(off.train_ssd)
        assert not presample_config(off).record_image1


def test_presamples_without_image1_are_a_one_line_error(tmp_path: Path, capsys) -> None:
    root = ["--root", str(tmp_path)]
    assert main(["presample", *root, "--n_presamples", "6", "--record_image1", "false"]) == 0
    before = [v.ref for v in RunStore(tmp_path).versions()]
    capsys.readouterr()
    assert main(["train-ssd", *root, "--iterations", "1"]) == 2
    error = capsys.readouterr().err.strip()
    assert "no camera-1 images" in error and "\n" not in error
    assert [v.ref for v in RunStore(tmp_path).versions()] == before
