"""The run's metrics log `R/metrics.jsonl`: append-only, one JSON event per line, for every writer.

`append_events` adds the events the file does not hold yet (compared line by line), so a
resumed run that recomputes its events appends only the new ones and an `evaluate` event
written by hand on the same root stays. A line cut short by a kill is dropped first.

Whose events they are: `run` logs its own (collect, train, eval; every eval event it writes
names the `scene` of its checkpoint). A standalone `evaluate` logs {"command": "evaluate"}
with its eval event; logs written before that key existed say the same by the scene they
lack. A run's figures (Table II, Fig. 4, sample efficiency) come from its own events only,
and events that differ only in which version of one content they name (`run --redo`,
`evaluate --redo`) are one event (`event_identity`).
"""

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

from siamgrasp.datasets.store import METRICS_FILE

# The event types of metrics.jsonl (the "event" key), each built in one place.
EVAL_EVENT = "eval"  # an evaluation's figures: pipeline.evaluate.eval_event
COLLECT_EVENT = "collect"  # a scene's trials and the SSD's share of them: pipeline.run
# In a proposed run's collect event: whether the SN's collapse guard refused its update.
SN_REFUSED = "sn_update_refused"
TRAIN_EVENT = "train"  # an SSD checkpoint after a scene: pipeline.run
# An eval event's breakdowns of a cell of several kinds / sizes (pipeline.evaluate.figures_of),
# and their entry for trials measured against no object (sim.object_index -1).
PER_KIND, PER_SIZE, NO_KIND = "per_kind", "per_size", "none"
# The command that wrote an event, where it is not the run: a standalone `evaluate`.
COMMAND, EVALUATE_COMMAND = "command", "evaluate"
# The keys of an event that name versions ("ssd@v3"), by the kind of artifact they name.
VERSION_KEYS = {"eval": "dataset", "trials": "dataset", "ssd": "checkpoint"}


def events_of(events: list[dict], kind: str) -> list[dict]:
    """The events of one type, in log order."""
    return [e for e in events if e.get("event") == kind]


def standalone(event: dict) -> bool:
    """Whether `event` is a standalone `evaluate`'s eval event, not one of its run's own."""
    if event.get("event") != EVAL_EVENT:
        return False
    return event.get(COMMAND) == EVALUATE_COMMAND or "scene" not in event


def run_events(events: Iterable[dict]) -> list[dict]:
    """A run's own events (every event but the standalone evaluations), in log order."""
    return [e for e in events if not standalone(e)]


def event_identity(event: dict, content_of: Callable[[str, str], str | None]) -> str:
    """What makes an event itself: its line with each version it names replaced by that
    version's content hash (`content_of(kind, ref)`, None where unknown keeps the ref)."""
    named = {
        key: content_of(kind, event[key]) or event[key]
        for key, kind in VERSION_KEYS.items()
        if isinstance(event.get(key), str)
    }
    return event_line({**event, **named})


def unique_events(events: Iterable[dict], identity: Callable[[dict], str]) -> list[dict]:
    """`events` with each identity once (its first occurrence), in order."""
    seen: set[str] = set()
    kept = []
    for event in events:
        key = identity(event)
        if key not in seen:
            seen.add(key)
            kept.append(event)
    return kept


def event_line(event: dict) -> str:
    return json.dumps(event, sort_keys=True)


def append_events(root: Path, events: list[dict]) -> None:
    """Append each event of `events` not already in the log, in order; fsync'd."""
    path = Path(root) / METRICS_FILE
    text = path.read_text() if path.exists() else ""
    if text and not text.endswith("\n"):  # a kill mid-write: drop the partial line
        text = text[: text.rfind("\n") + 1]
        path.write_text(text)
    present = set(text.splitlines())
    lines = dict.fromkeys(event_line(event) for event in events)  # each once, in order
    new = [line for line in lines if line not in present]
    if not new:
        return
    with path.open("a") as handle:
        handle.write("".join(line + "\n" for line in new))
        handle.flush()
        os.fsync(handle.fileno())


# Sample efficiency: the share of condition (1) a run must reach, and the keys that say when.
EFFICIENCY_THRESHOLD = 0.9
FIRST_REACHED, STAYS_FROM = "trials_until_cond1_90", "trials_cond1_stays_90"


def sample_efficiency(events: Iterable[dict]) -> dict[str, int | None]:
    """One run's trials until condition (1) first reached EFFICIENCY_THRESHOLD, and from
    which it stayed at or above it to the last evaluation (None when never, or when a
    scene's trials are not logged): {FIRST_REACHED: n, STAYS_FROM: n}.

    An eval event's `scene` m names its checkpoint, trained on scenes 0..m: its trials are
    the collect events' per-scene trials summed over those scenes. Standalone evaluations
    are not the run's; the last evaluation of a scene counts."""
    events = run_events(events)
    per_scene = {e["scene"]: e["trials"] for e in events_of(events, COLLECT_EVENT)}
    rates = {
        e["scene"]: float(e["cond1"])
        for e in events_of(events, EVAL_EVENT)
        if isinstance(e.get("cond1"), int | float) and isinstance(e.get("scene"), int)
    }
    trained_on = _cumulative(per_scene)
    ordered = sorted(rates.items())
    reached = [scene for scene, rate in ordered if rate >= EFFICIENCY_THRESHOLD]
    stays = None
    for scene, rate in reversed(ordered):
        if rate < EFFICIENCY_THRESHOLD:
            break
        stays = scene
    return {
        FIRST_REACHED: trained_on.get(reached[0]) if reached else None,
        STAYS_FROM: trained_on.get(stays) if stays is not None else None,
    }


def _cumulative(per_scene: dict[int, int]) -> dict[int, int]:
    """{scene m: trials of scenes 0..m}, as far as every scene from 0 is known."""
    found, total, scene = {}, 0, 0
    while scene in per_scene:
        total += int(per_scene[scene])
        found[scene] = total
        scene += 1
    return found
