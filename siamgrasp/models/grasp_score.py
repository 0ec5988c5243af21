"""The grasp score S of Eq. 6 and the figures that say how well S ranks grasps.

S_d = norm(|f(d) - mean_{d'} f(d')|): the Euclidean distance D of a trial's SN embedding
from the mean embedding of the optimum pre-samples d', mapped by `norm` so that S is large
(near 1) at the optimum and small far from it, always in [0, 1]. The paper leaves `norm`
undefined; `NORMS` lists the choices (see `normalise`).

Numpy only.
"""

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from siamgrasp.config_checks import one_of, positive
from siamgrasp.errors import DatasetError

Norm = Literal["minmax", "exp", "clip"]
NORMS = get_args(Norm)
Centres = Literal["per_size", "nearest_group", "one"]
CENTRES = get_args(Centres)


@dataclass(frozen=True)
class ScoreConfig:
    """How the scoring stages turn SN distances into S. Not part of the SN's design: a
    rescore with another norm reuses the same SN checkpoint."""

    # Eq. 6's norm. Per image (min-max is not), so S is stable across rescoring and a
    # single trial can be scored. "clip", not "exp": Eq. 5 leaves every "different" trial
    # near D^2 = margin, where exp still gives S ~ 1/e, a floor of positive weight in Eq. 1
    # that held the paper-size loop off the optimum; clip gives those trials S = 0 (docs/method.md,
    # "Eq. 6's norm").
    norm: Norm = "clip"
    # d-bar' in a cell of several designed optima (design groups, one per kind and size):
    # "per_size", one centre per size over every kind (a mixed cell's kinds share one, sizes
    # keep their own: what the seeds kept, docs/method.md, "Several designed optima");
    # "nearest_group", D to the nearest group's centre; "one", one centre of every optimum
    # pre-sample, the paper's single d-bar'. One group: the three are the same.
    centres: Centres = "per_size"

    def __post_init__(self) -> None:
        one_of("ScoreConfig", "norm", self.norm, NORMS)
        one_of("ScoreConfig", "centres", self.centres, CENTRES)

    def groups(self, optimum_groups: np.ndarray | None, n_sizes: int) -> np.ndarray | None:
        """The groups Eq. 6 measures against (None: one centre). A group's index is its
        kind's times `n_sizes` plus its size's (`sim.config.group_of_slot`); no default, as a
        wrong count would merge or split the sizes without a word."""
        if optimum_groups is None or self.centres == "one":
            return None
        return optimum_groups % n_sizes if self.centres == "per_size" else optimum_groups

    def in_effect(self, n_kinds: int, n_sizes: int) -> Centres:
        """What the rule computes in a cell of `n_kinds` kinds at `n_sizes` sizes, by the
        name that computes it there: a record names the arithmetic, not the setting, so a
        cell whose groups the rule leaves apart records what every run before it did."""
        groups = n_kinds * n_sizes
        centres = {"nearest_group": groups, "per_size": n_sizes, "one": 1}[self.centres]
        if centres == groups:
            return "nearest_group"
        return "one" if centres == 1 else "per_size"


DEFAULT_SCORING = ScoreConfig()


def optimum_centre(optimum_embeddings: np.ndarray) -> np.ndarray:
    """Mean embedding of the optimum pre-samples: (M, E) -> (E,). The d-bar' of Eq. 6."""
    emb = _as_embeddings(optimum_embeddings, "optimum_embeddings")
    if emb.shape[0] == 0:
        raise DatasetError("optimum_centre needs at least one optimum embedding")
    return emb.mean(axis=0)


def distances(embeddings: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Euclidean distance D of each embedding from `centre`: (N, E), (E,) -> (N,)."""
    emb = _as_embeddings(embeddings, "embeddings")
    centre = np.asarray(centre, dtype=np.float64)
    if centre.shape != (emb.shape[1],):
        raise DatasetError(f"centre must have shape ({emb.shape[1]},), got {centre.shape}")
    return np.sqrt(((emb - centre) ** 2).sum(axis=1))


def normalise(D: np.ndarray, method: str, margin: float) -> np.ndarray:
    """Map distances D >= 0 (N,) to scores S in [0, 1], large near the optimum.

    - "minmax": 1 - (D - min D) / (max D - min D) over the scored set; all D equal -> 1.
      Uses the whole set, so one trial's S changes when the set does.
    - "exp": exp(-D^2 / margin). Per image; D^2 = margin (where the contrastive loss stops
      pushing different pairs apart, Eq. 5) gives S = 1/e.
    - "clip": clip(1 - D / sqrt(margin), 0, 1). Per image; 0 from D = sqrt(margin) on.
    """
    one_of("normalise", "method", method, NORMS)
    positive("normalise", "margin", margin)
    D = np.asarray(D, dtype=np.float64)
    if D.ndim != 1:
        raise DatasetError(f"distances must be a 1-D array, got shape {D.shape}")
    if method == "minmax":
        return _minmax(D)
    if method == "exp":
        return np.exp(-(D**2) / margin)
    return np.clip(1.0 - D / np.sqrt(margin), 0.0, 1.0)


def optimum_centres(optimum_embeddings: np.ndarray, groups: np.ndarray | None) -> np.ndarray:
    """One `optimum_centre` per design group: (M, E), groups (M,) ints -> (G, E), in the order
    of the groups present. `groups` None: one group."""
    emb = _as_embeddings(optimum_embeddings, "optimum_embeddings")
    groups = np.zeros(emb.shape[0], dtype=np.int64) if groups is None else np.asarray(groups)
    if groups.shape != (emb.shape[0],):
        raise DatasetError(f"need one group per optimum embedding: {groups.shape} vs {len(emb)}")
    return np.stack([optimum_centre(emb[groups == g]) for g in np.unique(groups)])


def grasp_scores(
    embeddings: np.ndarray,
    optimum_embeddings: np.ndarray,
    method: str,
    margin: float,
    groups: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 6 end to end: `(S, D)` of each embedding (N, E) against the optimum group (M, E).

    With several designed optima (a cell of several kinds or sizes; `groups` (M,) names each
    optimum embedding's), D is the distance to the nearest group's centre: the paper's
    "distance from the optimum grasping-position group" for a group that has one centre per
    design. The nearest, not the trial's own, because the robot does not know what it picked.
    """
    centres = optimum_centres(optimum_embeddings, groups)
    D = np.min([distances(embeddings, centre) for centre in centres], axis=0)
    return normalise(D, method, margin), D


def _minmax(D: np.ndarray) -> np.ndarray:
    if D.size == 0:
        return D.copy()
    low, high = float(D.min()), float(D.max())
    if high - low <= 0.0:
        return np.ones_like(D)
    return 1.0 - (D - low) / (high - low)


def _as_embeddings(values: np.ndarray, name: str) -> np.ndarray:
    emb = np.asarray(values, dtype=np.float64)
    if emb.ndim != 2:
        raise DatasetError(f"{name} must be (N, E), got shape {emb.shape}")
    return emb


# --- How well S ranks grasps (numpy only: scipy and sklearn are not installed here) ---------


def rank_average(values: np.ndarray) -> np.ndarray:
    """1-based ranks of `values` (N,), ties sharing their average rank (as scipy's rankdata)."""
    values = np.asarray(values, dtype=np.float64)
    order = np.argsort(values, kind="stable")
    sorted_values = values[order]
    # Start index of each run of equal values, and the run each sorted element belongs to.
    starts = np.flatnonzero(np.r_[True, sorted_values[1:] != sorted_values[:-1]])
    run = np.cumsum(np.r_[True, sorted_values[1:] != sorted_values[:-1]]) - 1
    ends = np.r_[starts[1:], len(values)]  # exclusive
    average = (starts + 1 + ends) / 2.0  # mean of ranks starts+1 .. ends
    ranks = np.empty(len(values), dtype=np.float64)
    ranks[order] = average[run]
    return ranks


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation of two (N,) arrays; NaN when either is constant or N < 2."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise DatasetError(f"spearman needs two equal 1-D arrays, got {x.shape} and {y.shape}")
    if len(x) < 2:
        return float("nan")
    rx, ry = rank_average(x) - (len(x) + 1) / 2.0, rank_average(y) - (len(y) + 1) / 2.0
    denom = np.sqrt((rx**2).sum() * (ry**2).sum())
    return float((rx * ry).sum() / denom) if denom > 0 else float("nan")


def roc_auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of `scores` for the boolean `positive` (N,).

    The Mann-Whitney form: the probability that a random positive scores above a random
    negative, ties counting one half. NaN when either class is empty.
    """
    scores = np.asarray(scores, dtype=np.float64)
    positive = np.asarray(positive, dtype=bool)
    if scores.shape != positive.shape or scores.ndim != 1:
        raise DatasetError(f"roc_auc needs two equal 1-D arrays, got {scores.shape}")
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    rank_sum = rank_average(scores)[positive].sum()
    return float((rank_sum - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def ranking_figures(
    S: np.ndarray, position_error_cm: np.ndarray, strict: np.ndarray
) -> dict[str, float | int]:
    """How well S ranks successful trials by their true distance from the optimum.

    `S`, `position_error_cm` (N,) floats and `strict` (N,) bools (condition (1) met) of the
    successful trials. Returns {"spearman": rho(S, error) (good: strongly negative),
    "roc_auc": AUC of `strict` from S (good: near 1), "n": N, "n_strict": positives}.
    """
    return {
        "spearman": spearman(S, position_error_cm),
        "roc_auc": roc_auc(S, strict),
        "n": int(np.asarray(S).shape[0]),
        "n_strict": int(np.asarray(strict, dtype=bool).sum()),
    }
