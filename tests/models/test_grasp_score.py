"""Eq. 6 and its norms against hand values; rank correlation and ROC AUC against brute force."""

import math
from itertools import product

import numpy as np
import pytest

from siamgrasp.errors import ConfigError, DatasetError
from siamgrasp.models.grasp_score import (
    ScoreConfig,
    distances,
    grasp_scores,
    normalise,
    optimum_centre,
    optimum_centres,
    rank_average,
    ranking_figures,
    roc_auc,
    spearman,
)

OPTIMUM = np.array([[0.1, 0.2], [0.3, 0.0]])  # centre (0.2, 0.1)
TRIALS = np.array([[0.2, 0.1], [0.5, 0.5], [0.2, -0.9]])  # D = 0, 0.5, 1.0


def test_centre_and_distances_of_eq6() -> None:
    centre = optimum_centre(OPTIMUM)
    assert np.allclose(centre, [0.2, 0.1])
    assert np.allclose(distances(TRIALS, centre), [0.0, 0.5, 1.0])


@pytest.mark.parametrize(
    ("method", "margin", "expected"),
    [
        ("minmax", 1.0, [1.0, 0.5, 0.0]),
        ("exp", 1.0, [1.0, math.exp(-0.25), math.exp(-1.0)]),
        ("exp", 0.25, [1.0, math.exp(-1.0), math.exp(-4.0)]),
        ("clip", 1.0, [1.0, 0.5, 0.0]),
        ("clip", 0.25, [1.0, 0.0, 0.0]),
        ("clip", 4.0, [1.0, 0.75, 0.5]),
    ],
)
def test_norms_by_hand(method: str, margin: float, expected: list[float]) -> None:
    S, D = grasp_scores(TRIALS, OPTIMUM, method, margin)
    assert np.allclose(D, [0.0, 0.5, 1.0])
    assert np.allclose(S, expected)


def test_minmax_of_equal_distances_is_one_and_depends_on_the_set() -> None:
    assert np.array_equal(normalise(np.array([0.7, 0.7]), "minmax", 1.0), [1.0, 1.0])
    # the same D = 0.5 scores differently in another set: min-max is relative
    assert normalise(np.array([0.5, 1.0]), "minmax", 1.0)[0] == 1.0
    assert normalise(np.array([0.0, 0.5]), "minmax", 1.0)[1] == 0.0


def test_normalise_rejects_unknown_norm() -> None:
    with pytest.raises(ConfigError, match="method"):
        normalise(np.array([0.1]), "softmax", 1.0)


def test_score_config_refuses_an_unknown_norm() -> None:
    with pytest.raises(ConfigError, match=r"ScoreConfig\.norm"):
        ScoreConfig(norm="softmax")


def test_rank_average_gives_ties_their_mean_rank() -> None:
    assert np.array_equal(rank_average(np.array([10, 20, 20, 30])), [1.0, 2.5, 2.5, 4.0])
    assert np.array_equal(rank_average(np.array([3.0, 1.0, 2.0])), [3.0, 1.0, 2.0])


def test_spearman_by_hand() -> None:
    # rho = 1 - 6 sum d^2 / (n (n^2 - 1)) = 1 - 12 / 60
    assert spearman(np.array([1, 2, 3, 4]), np.array([1, 3, 2, 4])) == pytest.approx(0.8)
    assert spearman(np.array([1, 2, 3]), np.array([9, 5, 1])) == pytest.approx(-1.0)
    assert math.isnan(spearman(np.array([1, 1, 1]), np.array([1, 2, 3])))


def test_roc_auc_by_hand_and_against_brute_force() -> None:
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    assert roc_auc(scores, np.array([True, False, True, False])) == pytest.approx(0.75)
    assert roc_auc(np.array([0.5, 0.5]), np.array([True, False])) == pytest.approx(0.5)
    assert math.isnan(roc_auc(scores, np.ones(4, dtype=bool)))
    rng = np.random.default_rng(0)
    s = rng.integers(0, 5, 40).astype(float)  # many ties
    pos = rng.random(40) < 0.4
    pairs = list(product(s[pos], s[~pos]))
    brute = sum(1.0 if a > b else 0.5 if a == b else 0.0 for a, b in pairs) / len(pairs)
    assert roc_auc(s, pos) == pytest.approx(brute)


def test_ranking_figures() -> None:
    S = np.array([1.0, 0.8, 0.3, 0.1])
    error = np.array([0.2, 0.9, 2.0, 4.0])
    figures = ranking_figures(S, error, error < 1.0)
    assert figures == {"spearman": pytest.approx(-1.0), "roc_auc": 1.0, "n": 4, "n_strict": 2}


def test_several_design_groups_score_against_the_nearest_centre() -> None:
    """Two designed optima (two kinds): each trial's D is to its nearest group's centre, not to
    the mean of both (which lies between them, near neither)."""
    optimum = np.array(
        [[0.0, 0.0], [0.2, 0.0], [1.0, 1.0], [1.0, 1.2]]
    )  # centres (0.1, 0), (1, 1.1)
    groups = np.array([0, 0, 3, 3])
    trials = np.array([[0.1, 0.0], [1.0, 1.1], [0.55, 0.55]])
    assert np.allclose(optimum_centres(optimum, groups), [[0.1, 0.0], [1.0, 1.1]])
    S, D = grasp_scores(trials, optimum, "exp", 1.0, groups)
    assert np.allclose(D, [0.0, 0.0, math.hypot(0.45, 0.55)])
    assert np.allclose(S[:2], 1.0)
    # one group named for all: bit-identical to no groups
    S_one, D_one = grasp_scores(TRIALS, OPTIMUM, "exp", 1.0, np.zeros(2, int))
    S_none, D_none = grasp_scores(TRIALS, OPTIMUM, "exp", 1.0)
    assert np.array_equal(S_one, S_none) and np.array_equal(D_one, D_none)
    with pytest.raises(DatasetError, match="one group per"):
        optimum_centres(optimum, groups[:3])
