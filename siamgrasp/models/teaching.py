"""The SN teaching signal y (Section III-D): are two camera-2 images "different"?

Two images are different when the number of pixels whose difference exceeds
`pixel_threshold` is above `count_threshold` (y = 1), else the same (y = 0). The count
threshold is calibrated on the pre-samples: optimum-vs-optimum pairs are "same",
optimum-vs-sub-optimum pairs are "different".

Why it works: camera 2 sees the object hanging from the gripper; a grasp off the optimum
makes the object droop (tilt) and shift, so the count of changed pixels grows with the offset.

Where camera 2 is several cameras (their pictures stacked, `robot.picture_rows`), the paper's
one camera leaves open whether y is one count over the stacked image (`one_count`, the
default) or the paper's test per camera (`per_picture`): one count and one calibrated
threshold per picture, the pair different when any picture is. One count lets the picture
that changes most for a cue set y, so each picture's own cue (the place in one, the angle in
another) is weighed at that picture's scale only per picture (bench_teaching_pictures.py).

Numpy only. Images are (H, W, 3) uint8 arrays, compared at the resolution they are given.
"""

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal, get_args

import numpy as np

from siamgrasp.config_checks import in_range, non_negative, require
from siamgrasp.datasets.records import LABEL_DIFFERENT, LABEL_SAME
from siamgrasp.errors import ConfigError, DatasetError
from siamgrasp.robot.camera import picture_rows

# Per-pixel threshold on the max-over-channels absolute difference (0..255). 30 is ~12% of the
# range: well above sensor-like noise (a few levels) and far below an object/background edge.
DEFAULT_PIXEL_THRESHOLD = 30
TeachingRule = Literal["one_count", "per_picture"]  # see the module's docstring
TEACHING_RULES = get_args(TeachingRule)
DEFAULT_TEACHING_RULE: TeachingRule = "one_count"


def pixel_difference_count(a: np.ndarray, b: np.ndarray, pixel_threshold: int) -> int:
    """Number of pixels whose max-over-channels |a - b| exceeds `pixel_threshold`.

    `a`, `b`: (H, W, 3) uint8 of the same shape. Returns an int in [0, H*W].
    """
    return int(picture_difference_counts(a, b, pixel_threshold, 1)[0])


def picture_difference_counts(
    a: np.ndarray, b: np.ndarray, pixel_threshold: int, pictures: int
) -> np.ndarray:
    """`pixel_difference_count` of each of `pictures` pictures stacked top to bottom in `a`
    and `b` (`picture_rows`): an int array of shape (pictures,)."""
    _check_image(a, "a")
    _check_image(b, "b")
    if a.shape != b.shape:
        raise DatasetError(f"cannot compare images of shapes {a.shape} and {b.shape}")
    diff = np.maximum(a, b) - np.minimum(a, b)  # |a - b| in uint8 without wrap-around
    # max over channels by hand: ~4x faster than diff.max(axis=-1) on (300, 300, 3)
    changed = np.maximum(np.maximum(diff[..., 0], diff[..., 1]), diff[..., 2]) > pixel_threshold
    per_row = np.count_nonzero(changed, axis=1)
    starts = np.cumsum([0, *picture_rows(len(per_row), pictures)[:-1]])
    return np.add.reduceat(per_row, starts).astype(np.int64)


@dataclass(frozen=True)
class TeachingSignal:
    """The calibrated pixel-difference test of Section III-D."""

    pixel_threshold: int = DEFAULT_PIXEL_THRESHOLD  # per-pixel |difference| above this counts
    # A pair is different when its count is above this: one float for one count over the whole
    # image (`one_count`), or a tuple, one per stacked picture, top to bottom (`per_picture`:
    # different when any picture's count is above its own).
    count_threshold: float | tuple[float, ...] = 0.0
    # How well count_threshold separated the calibration pairs (balanced accuracy in [0.5, 1]);
    # None when the signal was built by hand rather than calibrated.
    balanced_accuracy: float | None = None

    def __post_init__(self) -> None:
        owner = "TeachingSignal"
        require(
            isinstance(self.pixel_threshold, int) and not isinstance(self.pixel_threshold, bool),
            f"{owner}.pixel_threshold must be an int, got {self.pixel_threshold!r}",
        )
        in_range(owner, "pixel_threshold", self.pixel_threshold, 0, 254)
        if isinstance(self.count_threshold, tuple):
            require(len(self.count_threshold) >= 1, f"{owner}.count_threshold: an empty tuple")
        for threshold in self.thresholds:
            non_negative(owner, "count_threshold", threshold)
        if self.balanced_accuracy is not None:
            in_range(owner, "balanced_accuracy", self.balanced_accuracy, 0.0, 1.0)

    @property
    def thresholds(self) -> tuple[float, ...]:
        """One count threshold per picture compared (one for `one_count`)."""
        t = self.count_threshold
        return t if isinstance(t, tuple) else (t,)

    @property
    def rule(self) -> TeachingRule:
        return "per_picture" if isinstance(self.count_threshold, tuple) else "one_count"

    def counts(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The pair's count per picture this signal compares, (len(thresholds),)."""
        return picture_difference_counts(a, b, self.pixel_threshold, len(self.thresholds))

    def is_different(self, a: np.ndarray, b: np.ndarray) -> bool:
        """y = 1 for the pair (a, b): a count is above its `count_threshold`."""
        return bool(np.any(self.counts(a, b) > np.asarray(self.thresholds)))

    def label_against(
        self,
        image: np.ndarray,
        optimum_images: Sequence[np.ndarray],
        groups: np.ndarray | None = None,
    ) -> int:
        """The per-trial y stored in a dataset: `image` against the optimum pre-samples.

        LABEL_SAME (0) when the median difference count of `image` against the optimum
        images is <= `count_threshold` (per picture: every picture's), else LABEL_DIFFERENT
        (1). The median makes one odd pre-sample unable to flip the label. With several
        design groups (`groups` (M,), one per optimum image) the median is taken per group
        and the image is the same when it is the same as one group, as for S
        (grasp_score.grasp_scores): an image of one kind is not compared with another's.
        """
        if len(optimum_images) == 0:
            raise DatasetError("label_against needs at least one optimum image")
        counts = np.array([self.counts(image, opt) for opt in optimum_images], dtype=np.float64)
        groups = np.zeros(len(counts), int) if groups is None else np.asarray(groups)
        same = any(
            np.all(np.median(counts[groups == g], axis=0) <= np.asarray(self.thresholds))
            for g in np.unique(groups)
        )
        return LABEL_SAME if same else LABEL_DIFFERENT

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TeachingSignal":
        """Rebuild from `to_dict`'s output; unknown or ill-typed fields raise ConfigError."""
        if not isinstance(data, dict):
            raise ConfigError(f"TeachingSignal must be a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - {"pixel_threshold", "count_threshold", "balanced_accuracy"})
        require(not unknown, f"TeachingSignal has unknown fields {unknown}")
        if isinstance(data.get("count_threshold"), list):  # JSON's array: per picture
            data = {**data, "count_threshold": tuple(data["count_threshold"])}
        try:
            return cls(**data)
        except TypeError as exc:
            raise ConfigError(f"TeachingSignal: {exc}") from None


def calibrate(
    optimal_images: Sequence[np.ndarray],
    suboptimal_images: Sequence[np.ndarray],
    pixel_threshold: int = DEFAULT_PIXEL_THRESHOLD,
    optimal_groups: np.ndarray | None = None,
    suboptimal_groups: np.ndarray | None = None,
    rule: TeachingRule = DEFAULT_TEACHING_RULE,
    pictures: int = 1,
) -> TeachingSignal:
    """Choose the count threshold that best separates same pairs from different pairs.

    Same pairs: every optimum pre-sample against every other (i < j). Different pairs:
    every optimum pre-sample against every sub-optimum one. With design groups (one per
    pre-sample, both or neither given), only pairs within a group: two kinds' optima are not
    "the same" pixels, and the threshold is one for all groups. Each distinct count value c is a
    candidate split ("different iff count > c"); the split with the best balanced accuracy
    wins, ties going to the one with the widest gap to the next count value, then the lowest.
    The threshold is set in the middle of that gap, so it sits between the same and the
    different counts. `per_picture` (the images hold `pictures` stacked pictures) calibrates
    each picture's threshold so on that picture's counts alone; its balanced accuracy is the
    combined test's. Deterministic: no randomness.
    """
    if len(optimal_images) < 2 or len(suboptimal_images) < 1:
        raise DatasetError(
            "calibration needs at least 2 optimum and 1 sub-optimum pre-sample, got "
            f"{len(optimal_images)} and {len(suboptimal_images)}"
        )
    if rule not in TEACHING_RULES:
        raise ConfigError(f"teaching rule must be one of {TEACHING_RULES}, got {rule!r}")
    if (optimal_groups is None) != (suboptimal_groups is None):
        raise DatasetError("calibrate needs the groups of both pre-sample sets, or neither")
    if optimal_groups is None:  # one group: every pair
        optimal_groups = np.zeros(len(optimal_images), dtype=np.int64)
        suboptimal_groups = np.zeros(len(suboptimal_images), dtype=np.int64)
    split = pictures if rule == "per_picture" else 1
    same, different = _pair_counts_by_group(
        optimal_images, suboptimal_images, optimal_groups, suboptimal_groups, pixel_threshold, split
    )
    if rule == "one_count":
        threshold, accuracy = best_count_threshold(same[:, 0], different[:, 0])
        return TeachingSignal(pixel_threshold, threshold, accuracy)
    thresholds = np.array(
        [best_count_threshold(same[:, k], different[:, k])[0] for k in range(split)]
    )
    same_ok = np.all(same <= thresholds, axis=1).mean()
    different_ok = np.any(different > thresholds, axis=1).mean()
    accuracy = float(0.5 * (same_ok + different_ok))
    return TeachingSignal(pixel_threshold, tuple(float(t) for t in thresholds), accuracy)


def _pair_counts_by_group(
    optimal: Sequence[np.ndarray],
    suboptimal: Sequence[np.ndarray],
    optimal_groups: np.ndarray,
    suboptimal_groups: np.ndarray,
    pixel_threshold: int,
    pictures: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Same and different pair counts within each group, concatenated in group order, one
    column per picture: two (pairs, pictures) arrays."""
    opt_g, sub_g = np.asarray(optimal_groups), np.asarray(suboptimal_groups)
    if opt_g.shape != (len(optimal),) or sub_g.shape != (len(suboptimal),):
        raise DatasetError("calibrate needs one group per pre-sample")
    same, different = [], []
    for g in np.unique(np.concatenate([opt_g, sub_g])):
        opt = [optimal[i] for i in np.flatnonzero(opt_g == g)]
        sub = [suboptimal[i] for i in np.flatnonzero(sub_g == g)]
        if len(opt) < 2 or len(sub) < 1:
            raise DatasetError(
                f"calibration needs at least 2 optimum and 1 sub-optimum pre-sample in each "
                f"design group, got {len(opt)} and {len(sub)} in group {g}"
            )
        pairs_within = [(opt[i], opt[j]) for i in range(len(opt)) for j in range(i + 1, len(opt))]
        same.append(_pair_counts(pairs_within, pixel_threshold, pictures))
        different.append(
            _pair_counts([(a, b) for a in opt for b in sub], pixel_threshold, pictures)
        )
    return np.concatenate(same), np.concatenate(different)


def _pair_counts(pairs: list, pixel_threshold: int, pictures: int) -> np.ndarray:
    counts = [picture_difference_counts(a, b, pixel_threshold, pictures) for a, b in pairs]
    return np.asarray(counts, dtype=np.float64).reshape(len(pairs), pictures)


def best_count_threshold(same: np.ndarray, different: np.ndarray) -> tuple[float, float]:
    """`(count_threshold, balanced_accuracy)` splitting `same` counts from `different` ones."""
    values = np.unique(np.concatenate([same, different]))  # sorted candidate split points
    same_sorted, diff_sorted = np.sort(same), np.sort(different)
    # Fraction of same pairs judged same (count <= c) and of different pairs judged different.
    same_ok = np.searchsorted(same_sorted, values, side="right") / len(same_sorted)
    diff_ok = 1.0 - np.searchsorted(diff_sorted, values, side="right") / len(diff_sorted)
    accuracy = 0.5 * (same_ok + diff_ok)
    gaps = np.append(np.diff(values), 0.0)  # gap from each value to the next one up
    best = np.flatnonzero(np.isclose(accuracy, accuracy.max()))
    chosen = best[np.argmax(gaps[best])]  # argmax returns the first (lowest) of equal gaps
    threshold = float(values[chosen] + gaps[chosen] / 2.0)
    return threshold, float(accuracy[chosen])


def pair_counts_within(images: Sequence[np.ndarray], pixel_threshold: int) -> np.ndarray:
    """The difference count of every pair (i < j) of `images`: calibration's "same" pairs."""
    n = len(images)
    pairs = [(images[i], images[j]) for i in range(n) for j in range(i + 1, n)]
    return _pair_counts(pairs, pixel_threshold, 1)[:, 0]


def _check_image(image: np.ndarray, name: str) -> None:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise DatasetError(f"image {name} must be a uint8 numpy array")
    if image.ndim != 3 or image.shape[-1] != 3:
        raise DatasetError(f"image {name} must be (H, W, 3), got shape {image.shape}")
