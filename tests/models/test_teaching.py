"""The pixel-difference teaching signal on tiny hand-made images."""

import numpy as np
import pytest

from siamgrasp.datasets.records import LABEL_DIFFERENT, LABEL_SAME
from siamgrasp.errors import ConfigError, DatasetError
from siamgrasp.models.teaching import (
    TeachingSignal,
    best_count_threshold,
    calibrate,
    picture_difference_counts,
    pixel_difference_count,
)
from siamgrasp.robot import picture_rows


def test_count_uses_max_over_channels_and_a_strict_threshold() -> None:
    a = np.zeros((2, 3, 3), dtype=np.uint8)
    b = a.copy()
    b[0, 0] = (31, 0, 0)  # 31 > 30: counts
    b[0, 1] = (0, 30, 0)  # 30 is not above 30
    b[1, 1] = (10, 200, 0)  # the max channel decides
    b[1, 2] = (0, 0, 255)
    a[1, 0] = (100, 100, 100)
    b[1, 0] = (50, 100, 100)  # a > b: |difference| 50, no uint8 wrap-around
    assert pixel_difference_count(a, b, 30) == 4
    assert pixel_difference_count(b, a, 30) == 4
    assert pixel_difference_count(a, b, 0) == 5
    assert pixel_difference_count(a, a, 0) == 0


def test_count_rejects_mismatched_images() -> None:
    with pytest.raises(DatasetError, match="shapes"):
        pixel_difference_count(np.zeros((2, 2, 3), np.uint8), np.zeros((2, 3, 3), np.uint8), 30)
    with pytest.raises(DatasetError, match="uint8"):
        pixel_difference_count(np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), 30)


def _images() -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Optimum images: one distinct lit pixel each (pair count 2). Sub-optimum: a 20-pixel
    block far from them (count 21 against an optimum image)."""
    optimal = []
    for k in range(4):
        image = np.zeros((10, 10, 3), dtype=np.uint8)
        image[0, k] = 200
        optimal.append(image)
    suboptimal = []
    for row in (6, 8):
        image = np.zeros((10, 10, 3), dtype=np.uint8)
        image[row : row + 2] = 200  # 2 rows x 10 = 20 pixels
        suboptimal.append(image)
    return optimal, suboptimal


def test_calibration_puts_the_threshold_between_same_and_different_counts() -> None:
    optimal, suboptimal = _images()
    signal = calibrate(optimal, suboptimal, pixel_threshold=30)
    assert signal.count_threshold == pytest.approx((2 + 21) / 2)
    assert signal.balanced_accuracy == 1.0
    assert not signal.is_different(optimal[0], optimal[3])
    assert signal.is_different(optimal[0], suboptimal[1])
    assert signal.label_against(optimal[2], optimal) == LABEL_SAME
    assert signal.label_against(suboptimal[0], optimal) == LABEL_DIFFERENT


def test_best_threshold_by_hand() -> None:
    threshold, accuracy = best_count_threshold(np.array([1.0, 2, 3]), np.array([10.0, 11]))
    assert (threshold, accuracy) == (6.5, 1.0)
    # overlap: splits after 1 and after 5 both reach 0.75; 5 has the wider gap (to 8)
    threshold, accuracy = best_count_threshold(np.array([1.0, 5]), np.array([3.0, 8]))
    assert (threshold, accuracy) == (6.5, 0.75)


def test_label_against_uses_the_median_count() -> None:
    optimal, _ = _images()
    odd = np.zeros((10, 10, 3), dtype=np.uint8)
    odd[4:7] = 255  # 30 pixels: far from every optimum image
    signal = TeachingSignal(pixel_threshold=30, count_threshold=11.5)
    # one odd optimum image among five cannot flip the label of a typical one
    assert signal.label_against(optimal[0], [*optimal, odd]) == LABEL_SAME
    with pytest.raises(DatasetError):
        signal.label_against(optimal[0], [])


def test_calibration_needs_both_groups_and_signal_validates() -> None:
    optimal, suboptimal = _images()
    with pytest.raises(DatasetError, match="at least 2 optimum"):
        calibrate(optimal[:1], suboptimal)
    with pytest.raises(ConfigError, match="pixel_threshold"):
        TeachingSignal(pixel_threshold=300)
    with pytest.raises(ConfigError, match="unknown"):
        TeachingSignal.from_dict({"pixel_threshold": 30, "bogus": 1})
    signal = TeachingSignal(30, 11.5, 0.9)
    assert TeachingSignal.from_dict(signal.to_dict()) == signal


def test_design_groups_calibrate_and_label_within_their_own_group() -> None:
    """Two kinds: the second's images are the first's with a 30-pixel block more (a bigger
    object, far in pixels). Calibrated per group, the threshold is the one-group threshold;
    pooled, the cross-kind "same" pairs (count 30-32) would move it. A trial of either kind is
    labelled against its nearest group."""
    optimal, suboptimal = _images()

    def bigger(image: np.ndarray) -> np.ndarray:
        image = image.copy()
        image[3:6] = 120
        return image

    other, other_sub = [bigger(i) for i in optimal], [bigger(i) for i in suboptimal]
    opt, sub = [*optimal, *other], [*suboptimal, *other_sub]
    opt_g, sub_g = np.repeat([0, 1], 4), np.repeat([0, 1], 2)
    signal = calibrate(opt, sub, 30, opt_g, sub_g)
    assert signal.count_threshold == pytest.approx((2 + 21) / 2)
    assert calibrate(opt, sub, 30).count_threshold != signal.count_threshold
    assert signal.label_against(other[1], opt, opt_g) == LABEL_SAME
    assert signal.label_against(optimal[1], opt, opt_g) == LABEL_SAME
    assert signal.label_against(other_sub[0], opt, opt_g) == LABEL_DIFFERENT
    with pytest.raises(DatasetError, match="each design group"):
        calibrate(opt, sub, 30, opt_g, np.array([0, 0, 0, 0]))
    with pytest.raises(DatasetError, match="or neither"):
        calibrate(opt, sub, 30, opt_g, None)


def _two_pictures(top_lit: int, bottom_lit: int) -> np.ndarray:
    """A 10 x 10 image of two stacked 5-row pictures, `top_lit` pixels lit in the top one's
    first row(s) and `bottom_lit` in the bottom one's (row-major from its first row)."""
    image = np.zeros((10, 10, 3), dtype=np.uint8)
    image[:5].reshape(50, 3)[:top_lit] = 200
    image[5:].reshape(50, 3)[:bottom_lit] = 200
    return image


def test_picture_counts_split_the_stacked_rows_and_sum_to_the_one_count() -> None:
    a, b = _two_pictures(0, 0), _two_pictures(7, 3)
    assert picture_difference_counts(a, b, 30, 2).tolist() == [7, 3]
    assert picture_difference_counts(a, b, 30, 1).tolist() == [10]
    assert pixel_difference_count(a, b, 30) == 10
    assert picture_rows(10, 3) == [4, 3, 3]  # the first pictures a row taller


def test_per_picture_calls_a_change_different_that_one_count_calls_the_same() -> None:
    """Optimum images differ a little in both pictures; sub-optimum ones a lot in the top
    picture only (like the place in the closing-axis picture). A trial changed only in the
    bottom picture (like a skew seen from above), by more than any optimum pair there but by
    fewer pixels than the one count's threshold, is "the same" to one count and "different"
    per picture."""
    optimal = [_two_pictures(k, k % 2) for k in range(4)]  # pair counts <= 3 top, <= 1 bottom
    suboptimal = [_two_pictures(40, 1), _two_pictures(45, 0)]
    one = calibrate(optimal, suboptimal, 30)
    per = calibrate(optimal, suboptimal, 30, rule="per_picture", pictures=2)
    assert one.rule == "one_count" and per.rule == "per_picture"
    assert len(per.thresholds) == 2 and per.thresholds[1] < one.count_threshold
    skewed = _two_pictures(1, 12)  # 12 changed pixels below: far beyond an optimum pair's 1
    assert one.label_against(skewed, optimal) == LABEL_SAME
    assert per.label_against(skewed, optimal) == LABEL_DIFFERENT
    assert per.label_against(optimal[1], optimal) == LABEL_SAME
    assert per.label_against(suboptimal[0], optimal) == LABEL_DIFFERENT
    assert per.is_different(optimal[0], skewed) and not one.is_different(optimal[0], skewed)
    assert TeachingSignal.from_dict(per.to_dict()) == per  # the tuple survives JSON's list
    with pytest.raises(ConfigError, match="teaching rule"):
        calibrate(optimal, suboptimal, 30, rule="bogus")
    with pytest.raises(ConfigError, match="count_threshold"):
        TeachingSignal(30, (10.0, -1.0))
