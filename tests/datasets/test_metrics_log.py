"""metrics.jsonl is append-only: re-appending is a no-op, other writers' events stay."""

import json

from siamgrasp.datasets.metrics import append_events


def _events(root):
    return [json.loads(line) for line in (root / "metrics.jsonl").read_text().splitlines()]


def test_append_events_keeps_others_and_never_duplicates(tmp_path) -> None:
    by_hand = {"event": "eval", "ssd": "ssd@v1", "cond1": 0.5}
    append_events(tmp_path, [by_hand])
    run_events = [{"event": "collect", "scene": 0}, {"event": "train", "iteration": 3}]
    append_events(tmp_path, run_events[:1])
    append_events(tmp_path, run_events)  # a resumed run recomputes all of its events
    assert _events(tmp_path) == [by_hand, *run_events]


def test_a_line_cut_short_by_a_kill_is_dropped(tmp_path) -> None:
    append_events(tmp_path, [{"event": "collect", "scene": 0}])
    with (tmp_path / "metrics.jsonl").open("a") as handle:
        handle.write('{"event": "coll')  # killed mid-write
    append_events(tmp_path, [{"event": "collect", "scene": 0}, {"event": "collect", "scene": 1}])
    assert [e["scene"] for e in _events(tmp_path)] == [0, 1]
