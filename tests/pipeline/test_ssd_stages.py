"""The `train-ssd` and `evaluate` stages, and `collect --ssd`, end to end through the real CLI."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore, read_top_images, read_trial_table
from siamgrasp.datasets.records import SOURCE_RANDOM, SOURCE_SSD
from siamgrasp.errors import TrainingDiverged
from siamgrasp.models.device import resolve_precision
from siamgrasp.models.ssd import SSDConfig
from siamgrasp.pipeline.evaluate import EvaluateConfig, EvaluationWorkers, evaluate
from siamgrasp.pipeline.proposer import ssd_proposer
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.train_ssd import TrainSSDConfig, train_ssd
from siamgrasp.sim import PickingWorld, WorldConfig

COLLECT = ["collect", "--episodes", "2", "--n_obj", "2", "--max_attempts", "10"]
# D1 the trials alone (this root has no pre-samples): the ablation both methods take.
TRAIN = ["train-ssd", "--method", "baseline", "--with_presamples", "false", "--iterations", "3"]


def cli(*args: str | Path) -> int:
    return main([str(a) for a in args])


def version_refs(root: Path) -> list[str]:
    return [v.ref for v in RunStore(root).versions()]


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    error = capsys.readouterr().err.strip()
    assert error.startswith("siamgrasp ") and "error:" in error and "\n" not in error
    return error


def checkpoint_extra(root: Path, ref: str) -> dict:
    version = RunStore(root).resolve(ref, kind="checkpoint")
    return json.loads((version.path / "checkpoint.json").read_text())["extra"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A root with trials@v1 (2 random-policy scenes) and ssd@v1 (3 baseline iterations)."""
    root = tmp_path_factory.mktemp("ssd-run")
    assert cli(*COLLECT, "--root", root, "--seed", "3") == 0
    table = read_trial_table(RunStore(root).latest("trials").path)
    assert table["grasp.success"].any(), "the fixture needs a successful trial to train on"
    assert cli(*TRAIN, "--root", root, "--seed", "5") == 0
    return root


def test_train_ssd_writes_a_checkpoint_naming_its_trials(trained: Path) -> None:
    store = RunStore(trained)
    trials = store.resolve("trials@1")
    ssd = store.resolve("ssd@1", kind="checkpoint")
    assert ssd.stage == "train-ssd" and ssd.kind == "checkpoint"
    assert ssd.inputs == [{"name": "trials", "version": 1, "content_hash": trials.content_hash}]
    assert ssd.config["method"] == "baseline" and ssd.config["iterations"] == 3
    assert {p.name for p in ssd.path.iterdir()} >= {"weights.safetensors", "checkpoint.json"}
    extra = checkpoint_extra(trained, "ssd@1")
    assert extra["iterations_total"] == 3 and np.isfinite(extra["loss_last"])
    saved = json.loads((ssd.path / "checkpoint.json").read_text())["config"]["ssd"]
    assert saved["potential_alpha"] is False and saved["use_score_weight"] is False


def test_training_is_deterministic_for_a_seed(trained: Path, tmp_path: Path) -> None:
    first = RunStore(trained).resolve("ssd@1", kind="checkpoint").content_hash
    for name in ("same", "other"):  # the same trials in fresh roots
        (tmp_path / name / "datasets").mkdir(parents=True)
        shutil.copytree(trained / "datasets" / "trials", tmp_path / name / "datasets" / "trials")
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # the stage pins its own count (1) and restores the caller's
    try:
        assert cli(*TRAIN, "--root", tmp_path / "same", "--seed", "5") == 0
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(threads)
    assert cli(*TRAIN, "--root", tmp_path / "other", "--seed", "6") == 0
    same = RunStore(tmp_path / "same").resolve("ssd@1", kind="checkpoint")
    other = RunStore(tmp_path / "other").resolve("ssd@1", kind="checkpoint")
    assert same.content_hash == first
    assert other.content_hash != first
    weights_a = load_file(same.path / "weights.safetensors")
    weights_b = load_file(other.path / "weights.safetensors")
    assert any(not torch.equal(weights_a[k], weights_b[k]) for k in weights_a)


def test_continue_from_accumulates_iterations(trained: Path, tmp_path: Path) -> None:
    root = tmp_path / "continued"
    shutil.copytree(trained, root)
    assert cli(*TRAIN[:-1], "2", "--root", root, "--seed", "5", "--continue-from", "ssd@1") == 0
    store = RunStore(root)
    continued = store.resolve("ssd@2", kind="checkpoint")
    assert [i["name"] for i in continued.inputs] == ["trials", "ssd"]
    assert continued.inputs[1]["content_hash"] == store.resolve("ssd@1", "checkpoint").content_hash
    assert checkpoint_extra(root, "ssd@2")["iterations_total"] == 3 + 2
    first = load_file(store.resolve("ssd@1", "checkpoint").path / "weights.safetensors")
    second = load_file(continued.path / "weights.safetensors")
    assert any(not torch.equal(first[k], second[k]) for k in first)  # it did train further


def test_proposed_mode_refuses_unscored_trials(trained: Path, capsys) -> None:
    before = version_refs(trained)
    proposed = ["train-ssd", "--iterations", "3", "--root", trained, "--seed", "5"]
    assert cli(*proposed, "--with_presamples", "false") == 2
    error = one_line_error(capsys)
    assert "unscored" in error and "trials@v1" in error and "score" in error
    # With the pre-samples in D1 (the default) it asks for them first.
    assert cli(*proposed) == 2
    assert "run `siamgrasp presample` first" in one_line_error(capsys)
    assert version_refs(trained) == before


def test_missing_checkpoint_refs_are_one_line_errors(trained: Path, capsys) -> None:
    before = version_refs(trained)
    commands = [
        ["evaluate", "--ssd", "ssd@9", "--trials_per_setup", "1"],
        [*TRAIN, "--continue-from", "ssd@9"],
        [*COLLECT, "--ssd", "ssd@9"],
    ]
    for command in commands:
        capsys.readouterr()
        assert cli(*command, "--root", trained) == 2
        error = one_line_error(capsys)
        assert "ssd" in error and "9" in error
    assert version_refs(trained) == before


def test_evaluate_reports_and_publishes_the_protocol(trained: Path, tmp_path: Path, capsys):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "eval"
    shutil.copytree(trained, root)
    capsys.readouterr()
    assert cli("evaluate", "--root", root, "--ssd", "ssd@1", "--seed", "7",
               "--trials_per_setup", "2") == 0  # fmt: skip
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert figures["trials"] == 10
    assert sorted(figures["per_setup"]) == ["1", "2", "3", "4", "5"]
    assert all(s["trials"] == 2 for s in figures["per_setup"].values())
    store = RunStore(root)
    version = store.latest("eval")
    assert version.stage == "evaluate" and version.inputs[0]["name"] == "ssd"
    table = read_trial_table(version.path)
    success = table["grasp.success"].astype(bool)
    strict = success & table["sim.strict"].astype(bool)
    assert figures["cond1"] == pytest.approx(strict.mean())
    assert figures["cond2"] == pytest.approx(success.mean())
    assert figures["cond1"] <= figures["cond2"]
    for n_objects, setup in figures["per_setup"].items():
        rows = table["scene.n_objects"] == int(n_objects)
        assert rows.sum() == 2  # one episode per setup, every trial a fresh scene of K objects
        assert setup["cond1"] == pytest.approx(strict[rows].mean())
        assert setup["cond2"] == pytest.approx(success[rows].mean())
    assert np.array_equal(np.unique(table["episode_index"]), np.arange(5))
    # An undertrained SSD detects nothing: the test phase still tries its most confident box.
    assert (table["grasp.source"] == SOURCE_SSD).all()
    dataset = LeRobotDataset("siamgrasp/eval", root=version.path)
    assert dataset.num_episodes == 5 and dataset.num_frames == 10
    metrics = [json.loads(line) for line in (root / "metrics.jsonl").read_text().splitlines()]
    assert metrics[-1]["eval"] == version.ref and metrics[-1]["cond1"] == figures["cond1"]


def test_evaluation_workers_give_the_trials_of_one_process(trained: Path, tmp_path: Path):
    """Each trial is its own seeded scene: 2 worker processes publish the same eval version."""
    hashes = []
    for workers in (1, 2):
        root = tmp_path / f"workers{workers}"
        shutil.copytree(trained, root)
        assert cli("evaluate", "--root", root, "--ssd", "ssd@1", "--seed", "7",
                   "--trials_per_setup", "2", "--workers", workers) == 0  # fmt: skip
        hashes.append(RunStore(root).latest("eval").content_hash)
    assert hashes[0] == hashes[1]


def test_kept_evaluation_workers_give_the_trials_of_one_process(trained: Path, tmp_path: Path):
    """Workers kept across evaluations (a run's) give each evaluation the trials of one
    process: what a worker ran before (another seed) leaves no trace."""
    root = tmp_path / "kept"
    shutil.copytree(trained, root)
    store = RunStore(root)
    ssd = store.resolve("ssd@1", kind="checkpoint")
    cell = {"config": EvaluateConfig(trials_per_setup=2, max_objects=3), "world": WorldConfig()}
    cell["policy"] = RandomPolicyConfig()

    def eval_hash(seed: int, workers) -> str:
        result, _ = evaluate(store, ssd=ssd, seed=seed, workers=workers, redo=True, **cell,
                             log=lambda _line: None)  # fmt: skip
        return result.version.content_hash

    alone = [eval_hash(seed, 1) for seed in (7, 8)]
    with EvaluationWorkers(2, cell["world"]) as kept:
        assert [eval_hash(seed, kept) for seed in (7, 8)] == alone
    assert alone[0] != alone[1]  # the seeds make other scenes: the comparison can fail


def test_collect_with_an_ssd_tries_its_candidates_first(trained: Path, tmp_path: Path) -> None:
    root = tmp_path / "ssd-collect"
    shutil.copytree(trained, root)
    store = RunStore(root)
    # Any box passes (conf_threshold 0), so the SSD proposes whatever its training made of it.
    detector = {"method": "baseline", "ssd": SSDConfig.of(conf_threshold=0.0)}
    trials = store.resolve("trials@1")
    config = TrainSSDConfig(iterations=2, with_presamples=False)
    ssd = train_ssd(store, seed=5, config=config, **detector, trials=trials, log=print)
    ref = ssd.version.ref.replace("@v", "@")
    assert cli("collect", "--episodes", "1", "--n_obj", "2", "--n_trial", "2", "--max_attempts",
               "4", "--fresh", "--ssd", ref, "--root", root, "--seed", "9") == 0  # fmt: skip
    version = store.latest("trials")
    assert any(i["name"] == "ssd" for i in version.inputs)
    table = read_trial_table(version.path)
    source = table["grasp.source"]
    assert source[0] == SOURCE_SSD
    # Algorithm 1: after N_trial = 2 failed candidates the robot tries random poses.
    success = table["grasp.success"].astype(bool)
    j = 0
    for t in range(len(source)):
        assert source[t] == (SOURCE_SSD if j < 2 else SOURCE_RANDOM), (t, source, success)
        j = 0 if success[t] else j + (source[t] == SOURCE_SSD)
    # The first trial's pose is the SSD's best candidate for the image it saw.
    world = PickingWorld(WorldConfig())
    top = read_top_images(version.path, [0])[0]
    best = ssd_proposer(ssd.version, world.camera)(top)[0]
    assert np.allclose(table["grasp.pose"][0], best, atol=1e-5)


def test_a_diverging_loss_is_a_one_line_error_and_no_version(trained: Path, tmp_path, capsys):
    root = tmp_path / "nan"
    shutil.copytree(trained, root)
    before = version_refs(root)
    # Finite but absurd weights (float32's largest): the first forward overflows to NaN.
    weights = RunStore(root).resolve("ssd@1", kind="checkpoint").path / "weights.safetensors"
    state = load_file(weights)
    first_conv = next(k for k in state if k.endswith("weight") and state[k].ndim == 4)
    state[first_conv] = torch.full_like(state[first_conv], torch.finfo(torch.float32).max)
    weights.chmod(0o644)
    save_file(state, str(weights))
    capsys.readouterr()
    assert cli(*TRAIN, "--root", root, "--seed", "5", "--continue-from", "ssd@1") == 2
    error = one_line_error(capsys)
    assert "loss" in error and "nan" in error.lower()
    assert version_refs(root) == before
    # An absurd learning rate through the stage's config: NaN within a few steps.
    store = RunStore(root)
    config = TrainSSDConfig(iterations=5, with_presamples=False)
    detector = {"method": "baseline", "ssd": SSDConfig.of(lr=1e30)}
    with pytest.raises(TrainingDiverged, match="loss"):
        train_ssd(store, seed=5, config=config, **detector, trials=store.resolve("trials@1"))
    assert version_refs(root) == before
    staging = root / ".staging"
    assert not staging.exists() or not any(staging.iterdir())  # nothing half-built left over


def test_auto_precision_is_recorded_as_the_one_this_machine_trained_in(
    trained: Path, tmp_path: Path
) -> None:
    resolved = resolve_precision("auto", "cpu")
    ssd = RunStore(trained).resolve("ssd@1", kind="checkpoint")  # trained with the default
    assert SSDConfig().train.train_precision == "auto"
    assert ssd.config["ssd"]["train"]["train_precision"] == resolved
    saved = json.loads((ssd.path / "checkpoint.json").read_text())["config"]["ssd"]
    assert saved["train_precision"] == resolved
    # Naming the resolved precision is the same run; naming the other one is not.
    other = {"fp32": "bf16", "bf16": "fp32"}[resolved]
    for precision, same in ((resolved, True), (other, False)):
        assert (
            cli(*TRAIN, "--root", trained, "--seed", "5", "--ssd.train.train_precision", precision)
            == 0
        )
        latest = RunStore(trained).latest("ssd", kind="checkpoint")
        assert (latest.ref == "ssd@v1") is same
        if not same:
            assert latest.content_hash != ssd.content_hash
