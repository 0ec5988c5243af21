"""Evaluation events completed from provenance, so figures need no more than the run itself.

The `evaluate` stage logs {"event": "eval", "ssd": "ssd@v3", "eval": "eval@v2", "cond1",
"cond2", "trials", "per_setup"}. The figures also want how far the SSD had trained, which
method trained it, the seed, and where in the trial history it stands; all of that is in the
provenance chain of the named versions:
- ssd_iterations: the sum of `iterations` over the `ssd` checkpoint and its `ssd` ancestors;
- method: train-ssd's `method` (checkpoints older than that field say `baseline: bool`);
- scene: the last episode of the trials version the checkpoint was trained on;
- seed: the seed of the `eval` dataset version.
Keys an event already has are kept; a ref that does not resolve adds nothing. A standalone
evaluation (`metrics.standalone`) is marked {"command": "evaluate"} before its scene is filled
in, so that it stays apart from the run's own after completion.
"""

from typing import Any

from siamgrasp.artifacts import SSD, TRIALS
from siamgrasp.datasets import RunStore, VersionInfo
from siamgrasp.datasets.layout import load_info
from siamgrasp.datasets.metrics import (
    COMMAND,
    EVAL_EVENT,
    EVALUATE_COMMAND,
    event_identity,
    standalone,
    unique_events,
)
from siamgrasp.errors import DatasetError


def complete_events(store: RunStore, events: list[dict]) -> list[dict]:
    """`events` with each eval event's missing keys filled from provenance (copies)."""
    return [_complete(store, e) if e.get("event") == EVAL_EVENT else e for e in events]


def distinct_events(store: RunStore, events: list[dict]) -> list[dict]:
    """`events` with each event counted once: events that name different versions of the same
    contents (a `--redo`) are one, the first kept (`metrics.event_identity`)."""
    hashes: dict[tuple[str, str], str | None] = {}

    def content_of(kind: str, ref: str) -> str | None:
        if (kind, ref) not in hashes:
            version = _resolve(store, ref, kind)
            hashes[(kind, ref)] = version.content_hash if version is not None else None
        return hashes[(kind, ref)]

    return unique_events(events, lambda event: event_identity(event, content_of))


def _complete(store: RunStore, event: dict) -> dict:
    found: dict[str, Any] = {COMMAND: EVALUATE_COMMAND} if standalone(event) else {}
    checkpoint = _resolve(store, event.get("ssd"), "checkpoint")
    if checkpoint is not None:
        found.update(ssd_facts(store, checkpoint))
    evaluation = _resolve(store, event.get("eval"), "dataset")
    if evaluation is not None and evaluation.seed is not None:
        found["seed"] = evaluation.seed
    return {**found, **event}


def ssd_facts(store: RunStore, checkpoint: VersionInfo) -> dict[str, Any]:
    """ssd_iterations, method and scene of an SSD checkpoint, as far as provenance tells."""
    facts: dict[str, Any] = {"method": checkpoint_method(checkpoint.config)}
    total = _total_iterations(store, checkpoint)
    if total is not None:
        facts["ssd_iterations"] = total
    trials = _input(store, checkpoint, TRIALS, "dataset")
    if trials is not None:
        facts["scene"] = int(load_info(trials.path)["total_episodes"]) - 1
    return facts


def checkpoint_method(config: dict) -> str:
    """The method an `ssd` checkpoint was trained with, from its train-ssd config."""
    if "method" in config:
        return str(config["method"])
    return "baseline" if config.get("baseline") else "proposed"


def _total_iterations(store: RunStore, checkpoint: VersionInfo) -> int | None:
    total, current, seen = 0, checkpoint, set()
    while current is not None and current.version not in seen:
        seen.add(current.version)
        iterations = current.config.get("iterations")
        if not isinstance(iterations, int):
            return None
        total += iterations
        current = _input(store, current, SSD, "checkpoint")
    return total


def _input(store: RunStore, info: VersionInfo, name: str, kind: str) -> VersionInfo | None:
    try:
        return store.input_of(info, name, kind)
    except DatasetError:  # a ref that does not resolve adds nothing
        return None


def _resolve(store: RunStore, ref: Any, kind: str) -> VersionInfo | None:
    if not isinstance(ref, str):
        return None
    try:
        return store.resolve(ref, kind)
    except DatasetError:
        return None
