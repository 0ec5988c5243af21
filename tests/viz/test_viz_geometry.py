"""Hand-computed checks of the viz helpers: box outlines, offsets, version of a trial, ticks."""

import math

import numpy as np

from siamgrasp.viz.colors import score_colors
from siamgrasp.viz.figures import offset_groups, success_curves
from siamgrasp.viz.geometry import box_outline, signed_offset_cm
from siamgrasp.viz.run_data import first_versions


def test_box_outline_axis_aligned_and_quarter_turn():
    np.testing.assert_allclose(
        box_outline((10, 20, 8, 2, 0.0)), [[6, 19], [14, 19], [14, 21], [6, 21], [6, 19]]
    )
    # theta = pi/2: the w axis points down the image (+y), the h axis to -x.
    np.testing.assert_allclose(
        box_outline((10, 20, 8, 2, math.pi / 2)),
        [[11, 16], [11, 24], [9, 24], [9, 16], [11, 16]],
        atol=1e-12,
    )


def test_signed_offset_along_the_object():
    # Optimum closing axis along x (theta 0): the object lies along y, so d is the y offset.
    optimum = np.array([[0.1, 0.2, 0.0], [0.1, 0.2, 0.0], [0.0, 0.0, math.pi / 2]])
    pose = np.array([[0.5, 0.23, 0.3], [0.1, 0.17, 0.0], [0.02, 0.9, 0.0]])
    # Third: closing axis along y, long axis at pi: d = -(x offset) = -2 cm.
    np.testing.assert_allclose(signed_offset_cm(pose, optimum), [3.0, -3.0, -2.0], atol=1e-9)


def test_first_version_of_each_trial():
    # v1 holds 3 frames, v2 (rescore of v1) 3, v3 5, v4 5: frames 3 and 4 arrived in v3.
    counts = [(2, 3), (4, 5), (1, 3), (3, 5)]
    np.testing.assert_array_equal(first_versions(np.arange(6), counts), [1, 1, 1, 3, 3, -1])


def test_offset_groups():
    d = np.array([0.0, 1.0, -1.01, 2.5, np.nan, -1.0])
    np.testing.assert_array_equal(offset_groups(d), [0, 0, 1, 2, 3, 0])


def test_success_curves_average_repeats():
    events = [
        {"event": "eval", "method": "a", "ssd_iterations": 5, "cond1": 0.2, "cond2": 0.4},
        {"event": "eval", "method": "a", "ssd_iterations": 5, "cond1": 0.4},
        {"event": "train", "loss": 1.0},
    ]
    curves, key = success_curves(events)
    assert key == "ssd_iterations"
    cond1, cond2 = curves[("", "a", "cond1")], curves[("", "a", "cond2")]
    assert (cond1.x.tolist(), cond1.mean.tolist(), cond1.n.tolist()) == ([5.0], [30.0], [2])
    # Two seeds at 20 and 40 %: the 95 % t interval is 30 +- 12.71 * 10 / sqrt(2), clipped.
    assert cond1.low.tolist() == [0.0] and cond1.high.tolist() == [100.0]
    assert (cond2.mean.tolist(), cond2.low.tolist(), cond2.high.tolist()) == (
        [40.0],
        [40.0],
        [40.0],
    )


def test_score_colours():
    low, high = score_colors(np.array([0.0, 1.0]))
    assert low[2] > low[1] and high[0] > 200 and high[1] > 200  # viridis: purple -> yellow


def test_each_method_keeps_its_colour_alone_or_together():
    from siamgrasp.viz.figures import method_color

    assert method_color("proposed", ["proposed"]) == method_color(
        "proposed", ["baseline", "proposed"]
    )
    assert method_color("baseline", ["baseline"]) != method_color("proposed", ["proposed"])
