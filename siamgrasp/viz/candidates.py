"""SSD candidates of a trial's camera-1 image, re-predicted by the checkpoint that proposed it.

Optional by design: a trial gets candidates only when the trials version that first held it
names an `ssd` checkpoint among its provenance inputs (collect's proposer) and
`siamgrasp.models.ssd` offers `load_ssd` / `predict`. Prediction in eval mode is
deterministic, so the recording can be made again at any time.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np

from siamgrasp.artifacts import SSD
from siamgrasp.datasets import RunStore, VersionInfo
from siamgrasp.errors import DatasetError


@dataclass(frozen=True)
class Candidates:
    """Candidates of one image, numbered by descending conf (row 0 = number 1)."""

    boxes: np.ndarray  # (M, 5) (cx, cy, w, h, theta), image pixels / rad
    conf: np.ndarray  # (M,) p(grasp), descending
    s: np.ndarray  # (M,) predicted grasp score
    checkpoint: str  # e.g. "ssd@v2"


def ssd_input(store: RunStore, trials_version: VersionInfo) -> VersionInfo | None:
    """The `ssd` checkpoint among a trials version's provenance inputs, if any."""
    for ref in trials_version.inputs:  # refs carry name and version (kind only sometimes)
        if ref.get("name") == SSD and ref.get("kind", "checkpoint") == "checkpoint":
            try:
                return store.get(SSD, int(ref["version"]), "checkpoint")
            except DatasetError:
                return None  # named but not in this run directory (e.g. copied runs)
    return None


class CandidatePredictor:
    """Loads each SSD checkpoint once and predicts candidates; inert without the SSD package."""

    def __init__(self, store: RunStore) -> None:
        self.store = store
        self._models: dict[int, Any] = {}
        self._api = _ssd_api()

    def __call__(self, trials_version: VersionInfo, image: np.ndarray) -> Candidates | None:
        checkpoint = ssd_input(self.store, trials_version) if self._api else None
        if checkpoint is None:
            return None
        load_ssd, predict = self._api
        if checkpoint.version not in self._models:
            self._models[checkpoint.version] = load_ssd(checkpoint.path)
        model, cfg = self._models[checkpoint.version]
        return _ranked_by_conf(predict(model, image, cfg), checkpoint.ref)


def _ssd_api() -> tuple[Any, Any] | None:
    """(load_ssd, predict) of siamgrasp.models.ssd, or None when it is not there (yet)."""
    try:
        from siamgrasp.models.ssd import load_ssd, predict
    except ImportError:
        return None
    return load_ssd, predict


def _ranked_by_conf(found: list[Any], checkpoint: str) -> Candidates:
    """Candidate objects (box, conf, s) -> arrays in descending conf (the paper's Fig. 5)."""
    boxes = np.array([c.box for c in found], dtype=np.float64).reshape(-1, 5)
    conf = np.array([c.conf for c in found], dtype=np.float64)
    s = np.array([c.s for c in found], dtype=np.float64)
    order = np.argsort(-conf, kind="stable")
    return Candidates(boxes[order], conf[order], s[order], checkpoint)
