"""kill -9 at every stage boundary and inside stages of a run, resumed each time; `run --redo`;
standalone evaluations: the versions, rows and events afterwards are exactly those of one
uninterrupted run (0 trials lost, 0 versions double-counted).

The run is the tiny preset cut to two scenes: 11 versions (pre-samples, per scene a collect,
an SN update and a rescore, per checkpoint a train-ssd and an evaluation).
"""

import json
import shutil
from pathlib import Path

import pytest
from fault_children import KILLED, cli, in_child, run_killed_at, run_loop

from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.datasets.metrics import EVAL_EVENT, events_of, sample_efficiency
from siamgrasp.pipeline.run_config import preset
from siamgrasp.viz.run_data import load_metrics, load_run

CONFIG = preset("tiny", n_env=2)
SEED = 5


def versions(root: Path) -> list[tuple]:
    """Every version of a root as it identifies itself: name, kind, number, hashes."""
    return [
        (v.name, v.kind, v.version, v.content_hash, v.provenance_key)
        for v in RunStore(root).versions()
    ]


def trial_rows(root: Path) -> list[tuple]:
    """(scene, trial in scene, success, pose) of every row of the latest trials version."""
    table = read_trial_table(RunStore(root).latest("trials").path)
    keys = ("episode_index", "frame_index", "grasp.success")
    return [
        (*(int(table[k][i]) for k in keys), tuple(table["grasp.pose"][i].round(9)))
        for i in range(len(table["index"]))
    ]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("faults") / "reference"
    assert in_child(run_loop, root, CONFIG, SEED) == 0
    return root


def publish_order(root: Path) -> list[str]:
    return json.loads((root.parent / f"{root.name}.order.json").read_text())


def kill_points(order: list[str]) -> list[tuple[str, int]]:
    """After every publish; before the first publish of each stage (its output built in
    staging, not yet renamed); and after the first trial of the first scene (mid-collect)."""
    points, seen = [], set()
    for k, entry in enumerate(order, start=1):
        stage = entry.split(":")[0]
        if stage == "collect" and not seen & {"collect"}:
            points.append(("trial", 1))
        if stage not in seen:
            points.append(("before", k))
            seen.add(stage)
        points.append(("after", k))
    return points


def test_every_kill_point_resumes_to_the_uninterrupted_run(reference: Path, tmp_path: Path):
    order = publish_order(reference)
    assert len(order) == 11 and order[0].startswith("presample:")
    root = tmp_path / "killed"
    points = kill_points(order)
    for point in points:
        assert in_child(run_killed_at, root, CONFIG, SEED, point) == KILLED, point
    assert in_child(run_loop, root, CONFIG, SEED) == 0
    assert versions(root) == versions(reference)  # no version lost, none made twice
    assert trial_rows(root) == trial_rows(reference)
    assert len(set(r[:2] for r in trial_rows(root))) == len(trial_rows(root))
    assert load_metrics(root) == load_metrics(reference)  # each event once, in order
    assert not any((root / ".staging").iterdir())  # every killed build was cleared
    assert not any((root / "journal").iterdir())
    assert len(points) == 11 + 6 + 1


@pytest.fixture(scope="module")
def evaluated_by_hand(reference: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reference run, then `evaluate --seed 7` twice (the second with --redo), then the
    report."""
    root = tmp_path_factory.mktemp("standalone") / "run"
    shutil.copytree(reference, root)
    evaluate = ["evaluate", "--root", root, "--seed", 7, "--trials_per_setup", 1]
    assert in_child(cli, *evaluate) == 0
    assert in_child(cli, *evaluate, "--redo") == 0
    assert in_child(cli, "report", "--root", root) == 0
    return root


def table2_row(root: Path) -> str:
    text = (root / "report" / "report.md").read_text()
    (row,) = [line for line in text.splitlines() if line.startswith("| cylinder")]
    return row


def test_a_standalone_evaluate_is_shown_apart_not_as_a_seed(evaluated_by_hand: Path):
    raw = events_of(load_metrics(evaluated_by_hand), EVAL_EVENT)
    assert [e.get("command") for e in raw] == [None, None, "evaluate", "evaluate"]
    run = load_run(RunStore(evaluated_by_hand))
    assert [e["seed"] for e in events_of(run.own_events, EVAL_EVENT)] == [SEED, SEED]
    (alone,) = run.standalone_evaluations  # the --redo's event: the same contents, once
    assert alone["seed"] == 7 and alone["eval"] == "eval@v3"
    cells = table2_row(evaluated_by_hand).split(" | ")
    assert "n=" not in cells[2]  # one seed: its rate, no interval
    text = (evaluated_by_hand / "report" / "report.md").read_text()
    standalone = text.split("## Standalone evaluations")[1].split("##")[0]
    assert [line for line in standalone.splitlines() if line.startswith("| eval@")] == [
        f"| eval@v3 | {alone['ssd']} | 7 | 6 | {100 * alone['cond1']:.1f} | "
        f"{100 * alone['cond2']:.1f} | 5 |"
    ]
    assert f"seeds {SEED}." in text.split("## Fig. 4")[1].split("##")[0]
    efficiency = sample_efficiency(run.own_events)
    cells = [str(v) if v is not None else "never" for v in efficiency.values()]
    assert f"| proposed | {SEED} | {cells[0]} | {cells[1]} |" in text.split("## Sample")[1]


def test_run_redo_rebuilds_every_version_and_counts_each_once(
    evaluated_by_hand: Path, reference: Path, tmp_path: Path
):
    root = tmp_path / "redone"
    shutil.copytree(evaluated_by_hand, root)
    before = versions(root)
    assert in_child(run_loop, root, CONFIG, SEED, True) == 0
    after = versions(root)
    assert len(after) == len(before) + 11  # every stage made again
    by_hand = {("eval", 3), ("eval", 4)}  # the standalone evaluations
    hashes = sorted((n, k, h) for n, k, v, h, _ in after if (n, v) not in by_hand)
    reference_hashes = [(n, k, h) for n, k, _, h, _ in versions(reference)]
    assert hashes == sorted(reference_hashes * 2)  # ... to the same contents
    assert trial_rows(root) == trial_rows(reference)
    assert len(events_of(load_metrics(root), EVAL_EVENT)) == 2 + 2 + 2  # run, by hand, redo
    run = load_run(RunStore(root))
    reference_run = load_run(RunStore(reference))
    assert run.own_events == reference_run.own_events  # the first of each content
    assert sample_efficiency(run.own_events) == sample_efficiency(reference_run.own_events)
    assert in_child(cli, "report", "--root", root) == 0
    assert table2_row(root) == table2_row(evaluated_by_hand)
    assert in_child(run_loop, root, CONFIG, SEED) == 0  # a plain run afterwards reuses all
    assert versions(root) == after
