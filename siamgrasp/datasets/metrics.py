"""The run's metrics log `R/metrics.jsonl`: append-only, one JSON event per line, for every writer.

`append_events` adds the events the file does not hold yet (compared line by line), so a
resumed run that recomputes its events appends only the new ones and an `evaluate` event
written by hand on the same root stays. A line cut short by a kill is dropped first.
"""

import json
import os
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


def events_of(events: list[dict], kind: str) -> list[dict]:
    """The events of one type, in log order."""
    return [e for e in events if e.get("event") == kind]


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
    new = []
    for event in events:
        line = event_line(event)
        if line not in present:
            new.append(line)
            present.add(line)
    if not new:
        return
    with path.open("a") as handle:
        handle.write("".join(line + "\n" for line in new))
        handle.flush()
        os.fsync(handle.fileno())
