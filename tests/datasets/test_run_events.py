"""Whose events a metrics log holds, each counted once, and the sample efficiency they give;
through `compare.gather` as a sweep's figures come from it."""

import json
from pathlib import Path

from siamgrasp.datasets.metrics import (
    FIRST_REACHED,
    STAYS_FROM,
    event_identity,
    run_events,
    sample_efficiency,
    standalone,
    unique_events,
)
from siamgrasp.pipeline.compare import gather

RUN = {"method": "proposed", "object": "cylinder", "optimum": "center", "seed": 0}


def collect_event(scene: int, trials: int) -> dict:
    return {"event": "collect", "scene": scene, "trials": trials, "ssd_share": 0.0, **RUN}


def eval_event(scene: int, cond1: float, **extra) -> dict:
    facts = {"ssd": f"ssd@v{scene + 1}", "eval": f"eval@v{scene + 1}", "trials": 100}
    return {"event": "eval", "scene": scene, "ssd_iterations": 10 * (scene + 1), **facts} | {
        "cond1": cond1,
        "cond2": 1.0,
        **RUN,
        **extra,
    }


def by_hand(seed: int, cond1: float) -> dict:
    """A standalone `evaluate`'s event: no scene, and it says which command made it."""
    event = eval_event(0, cond1, seed=seed, command="evaluate")
    del event["scene"]
    return event


def test_standalone_evaluations_are_not_the_runs():
    old = by_hand(9, 0.1)
    del old["command"]  # logged before the key existed: the missing scene still tells
    events = [collect_event(0, 5), eval_event(0, 0.5), by_hand(5, 0.2), old]
    assert [standalone(e) for e in events] == [False, False, True, True]
    assert run_events(events) == events[:2]


def test_events_naming_versions_of_one_content_are_one():
    first, redo = eval_event(0, 0.5), eval_event(0, 0.5) | {"eval": "eval@v7"}
    other = eval_event(0, 0.5) | {"eval": "eval@v8"}
    hashes = {"eval@v1": "sha256:a", "eval@v7": "sha256:a", "eval@v8": "sha256:b"}

    def identity(event):
        return event_identity(event, lambda _kind, ref: hashes.get(ref))

    assert unique_events([first, redo, other], identity) == [first, other]


def test_sample_efficiency_counts_the_trials_the_checkpoint_was_trained_on():
    scenes = [collect_event(n, 5 + n) for n in range(4)]  # 5, 6, 7, 8 trials: 5, 11, 18, 26
    rates = [0.5, 0.92, 0.88, 0.95]
    events = scenes + [eval_event(n, r) for n, r in enumerate(rates)]
    assert sample_efficiency(events) == {FIRST_REACHED: 11, STAYS_FROM: 26}
    assert sample_efficiency([*events, by_hand(3, 0.99)]) == sample_efficiency(events)
    dropped = scenes + [eval_event(n, r) for n, r in enumerate([0.5, 0.92, 0.95, 0.6])]
    assert sample_efficiency(dropped) == {FIRST_REACHED: 11, STAYS_FROM: None}
    never = scenes + [eval_event(n, 0.3) for n in range(4)]
    assert sample_efficiency(never) == {FIRST_REACHED: None, STAYS_FROM: None}
    unlogged = scenes[1:] + [eval_event(n, r) for n, r in enumerate(rates)]
    assert sample_efficiency(unlogged) == {FIRST_REACHED: None, STAYS_FROM: None}
    exactly = scenes + [eval_event(n, r) for n, r in enumerate([0.9, 0.9, 0.9, 0.9])]
    assert sample_efficiency(exactly) == {FIRST_REACHED: 5, STAYS_FROM: 5}


def _write_log(path: Path, events: list[dict]) -> None:
    path.mkdir(parents=True)
    (path / "metrics.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))


def test_gather_counts_the_runs_own_evaluations_with_their_sample_efficiency(tmp_path):
    scenes = [collect_event(n, 5) for n in range(3)]
    evals = [eval_event(n, r) for n, r in enumerate([0.5, 0.95, 0.97])]
    _write_log(tmp_path / "cylinder-center/proposed/seed0", [*scenes, *evals, by_hand(5, 0.1)])
    summary = gather(tmp_path)
    (run,) = summary["cylinder-center"]["proposed"]["runs"]
    assert (run["seed"], run["cond1"]) == (0, 0.97)
    assert (run[FIRST_REACHED], run[STAYS_FROM]) == (10, 10)
    assert summary["cylinder-center"]["proposed"]["cond1"]["n"] == 1
    gathered = (tmp_path / "compare_events.jsonl").read_text().splitlines()
    assert len(gathered) == len(scenes) + len(evals)  # the standalone one is not a run's
