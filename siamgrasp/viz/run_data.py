"""What the recording and the report read from a run directory (read-only).

- the latest trials version (the whole trial history) and, per trial, the version that
  first contained it;
- the latest pre-samples, the latest SN checkpoint and the SN embeddings of images;
- the events of R/metrics.jsonl (absent file: none; unknown events are kept, ignored later),
  each counted once (`eval_events.distinct_events`): the run's own, and the standalone
  evaluations beside them (`metrics.standalone`).
"""

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from siamgrasp.artifacts import PRESAMPLES, SN, TRIALS
from siamgrasp.datasets import (
    METRICS_FILE,
    RunStore,
    VersionInfo,
    read_presamples,
    read_side_images,
    read_trial_table,
)
from siamgrasp.datasets.layout import load_info
from siamgrasp.datasets.metrics import run_events, standalone
from siamgrasp.datasets.records import PresampleRecord
from siamgrasp.errors import DatasetError
from siamgrasp.viz.eval_events import complete_events, distinct_events

IMAGE_BATCH = 64  # images decoded at a time (memory bound: 64 x 300 x 300 x 3 = 17 MB)


@dataclass(frozen=True)
class TrialHistory:
    """The latest trials version, its columns, and where each trial first appeared."""

    info: VersionInfo  # the latest trials version
    table: dict[str, np.ndarray]  # read_trial_table of it, frame order
    first_version: np.ndarray  # (N,) int: the trials version that first held frame i
    versions: dict[int, VersionInfo]  # every trials version, by number

    @property
    def n(self) -> int:
        return len(self.table["index"])


def load_history(store: RunStore) -> TrialHistory:
    """The trial history of a run; DatasetError when it has no trials version."""
    latest = store.latest(TRIALS)
    if latest is None:
        raise DatasetError(f"no {TRIALS} dataset in {store.root}; run `siamgrasp collect` first")
    versions = {v.version: v for v in store.versions(TRIALS, "dataset")}
    table = read_trial_table(latest.path)
    counts = [(v, int(load_info(info.path)["total_frames"])) for v, info in versions.items()]
    return TrialHistory(latest, table, first_versions(table["index"], counts), versions)


@dataclass(frozen=True)
class RunData:
    """What the recording and the report show of a run, read once."""

    store: RunStore
    history: TrialHistory
    events: list[dict[str, Any]]  # the metrics log, each event once, eval events completed
    sn: "tuple[VersionInfo, Any, Any] | None"  # the latest SN checkpoint (load_sn)
    presample_info: VersionInfo | None
    presamples: list[PresampleRecord]

    @property
    def own_events(self) -> list[dict[str, Any]]:
        """The run's own events: what its figures and Table II are made of."""
        return run_events(self.events)

    @property
    def standalone_evaluations(self) -> list[dict[str, Any]]:
        """The eval events of standalone `evaluate` commands on the run's root."""
        return [e for e in self.events if standalone(e)]


def load_run(store: RunStore) -> RunData:
    """A run's trial history, metrics, SN and pre-samples; DatasetError without trials."""
    history = load_history(store)
    events = complete_events(store, distinct_events(store, load_metrics(store.root)))
    presample_info, presamples = load_presamples(store)
    return RunData(store, history, events, load_sn(store), presample_info, presamples)


def first_versions(index: np.ndarray, counts: list[tuple[int, int]]) -> np.ndarray:
    """For each global frame index, the first version (by number) whose frame count exceeds it.

    counts: [(version, total_frames)]. Trials versions only grow (collect appends, score and
    rescore keep the count), so this is the version whose stage added the trial.
    """
    index = np.asarray(index, dtype=np.int64)
    found = np.full(index.shape, -1, dtype=np.int64)
    for version, total in sorted(counts, reverse=True):
        found[index < total] = version  # later (lower) versions overwrite: the first wins
    return found


def load_presamples(store: RunStore) -> tuple[VersionInfo | None, list[PresampleRecord]]:
    info = store.latest(PRESAMPLES)
    return (info, read_presamples(info.path)) if info is not None else (None, [])


def load_sn(store: RunStore) -> tuple[VersionInfo, Any, Any] | None:
    """(version, net, cfg) of the latest SN checkpoint, or None when the run has none."""
    info = store.latest(SN, kind="checkpoint")
    if info is None:
        return None
    from siamgrasp.models.siamese import load_siamese

    net, cfg, _ = load_siamese(info.path)
    return info, net, cfg


def embed(sn: tuple[VersionInfo, Any, Any] | None, images: np.ndarray) -> np.ndarray | None:
    """SN feature-space points (N, 2) of (N, H, W, 3) uint8 images; None without an SN."""
    if sn is None or len(images) == 0:
        return None
    from siamgrasp.models.sn_training import embed_images

    _, net, cfg = sn
    return embed_images(net, images, cfg)[:, :2]


def embed_trials(
    sn: tuple[VersionInfo, Any, Any] | None, path: Path, rows: np.ndarray
) -> np.ndarray | None:
    """SN points (len(rows), 2) of the camera-2 images of frames `rows`, read in batches."""
    if sn is None:
        return None
    chunks = [np.zeros((0, 2))]
    for batch in batches(rows):
        chunks.append(embed(sn, read_side_images(path, batch)))
    return np.concatenate(chunks)


def batches(rows: np.ndarray, size: int = IMAGE_BATCH) -> Iterator[np.ndarray]:
    rows = np.asarray(rows, dtype=np.int64)
    for start in range(0, len(rows), size):
        yield rows[start : start + size]


def own_events(root: Path) -> list[dict[str, Any]]:
    """The run's own events of R/metrics.jsonl, each once, as logged (for `compare`)."""
    return run_events(distinct_events(RunStore(root), load_metrics(root)))


def load_metrics(root: Path) -> list[dict[str, Any]]:
    """The JSON objects of R/metrics.jsonl in file order ([] when absent)."""
    return load_event_log(Path(root) / METRICS_FILE)


def load_event_log(path: Path) -> list[dict[str, Any]]:
    """The JSON objects of an event log (one per line) in file order ([] when absent).

    A line that is not a JSON object raises DatasetError naming the file and line.
    """
    if not path.is_file():
        return []
    events = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
        except json.JSONDecodeError as error:
            raise DatasetError(f"{path}:{number}: not JSON ({error.msg})") from None
        if not isinstance(event, dict):
            raise DatasetError(f"{path}:{number}: expected a JSON object")
        events.append(event)
    return events


def short_hash(info: VersionInfo) -> str:
    return info.content_hash.split(":")[-1][:12]


def describe(info: VersionInfo | None) -> str:
    """'trials@v3 (stage collect, seed 0, sha256 1a2b...)' or 'none'."""
    if info is None:
        return "none"
    return f"{info.ref} (stage {info.stage}, seed {info.seed}, sha256 {short_hash(info)})"
