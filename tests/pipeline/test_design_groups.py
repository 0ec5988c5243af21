"""Design groups: one designed optimum per kind and size, each shown by its own pre-samples.

`presample` cycles through the groups (`reset_group` lays out one object of a group), the
pre-samples record their group, and the score stage measures S against the nearest group's
centre (tests/models/test_grasp_score.py checks that arithmetic by hand).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore, read_side_images, read_trial_table
from siamgrasp.datasets.features import SCORE, SUCCESS, presample_frame, presample_from_row
from siamgrasp.datasets.presamples import open_presamples
from siamgrasp.datasets.records import PresampleRecord
from siamgrasp.errors import ConfigError, DatasetError
from siamgrasp.models.grasp_score import DEFAULT_SCORING, ScoreConfig, grasp_scores
from siamgrasp.models.siamese import SiameseConfig, load_siamese
from siamgrasp.models.sn_training import embed_images
from siamgrasp.pipeline.collect import CollectConfig, collect
from siamgrasp.pipeline.presample import PresampleConfig, presample, presample_plan
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.run_config import preset
from siamgrasp.pipeline.score import load_presample_set, rescore, score
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.config import group_label, group_of_slot, kind_of_slot, size_of_slot

MIX_SIZES = WorldConfig(object="ladle,rice_paddle", sizes="0.8,1")


def test_reset_group_lays_out_one_object_of_that_group() -> None:
    world = PickingWorld(MIX_SIZES)
    assert world.n_design_groups == 4
    for group in range(4):
        world.reset_group(seed=11, group=group)
        (slot,) = world.object_indices_left
        assert group_of_slot(MIX_SIZES, slot) == group
    labels = [group_label(MIX_SIZES, g) for g in range(4)]
    assert labels == ["ladle x0.8", "ladle x1", "rice_paddle x0.8", "rice_paddle x1"]
    slots = [g * MIX_SIZES.max_objects for g in range(4)]
    assert [(kind_of_slot(MIX_SIZES, s), size_of_slot(MIX_SIZES, s)) for s in slots] == [
        ("ladle", 0.8),
        ("ladle", 1.0),
        ("rice_paddle", 0.8),
        ("rice_paddle", 1.0),
    ]
    with pytest.raises(ConfigError, match="group"):
        world.reset_group(seed=0, group=4)


def test_one_group_is_the_one_object_scene_of_before() -> None:
    world = PickingWorld(WorldConfig())
    top_group = world.reset_group(seed=7, group=0).top
    assert np.array_equal(top_group, world.reset(seed=7, n_objects=1).top)


def test_the_plan_shows_every_group_and_refuses_too_few() -> None:
    plan = presample_plan(PresampleConfig(n_presamples=30), 3)
    optimum = [g for optimal, g in plan if optimal]
    suboptimal = [g for optimal, g in plan if not optimal]
    assert [optimum.count(g) for g in range(3)] == [5, 5, 5]
    assert [suboptimal.count(g) for g in range(3)] == [5, 5, 5]
    assert presample_plan(PresampleConfig(n_presamples=6), 1) == [(True, 0)] * 3 + [(False, 0)] * 3
    with pytest.raises(ConfigError, match="2 design groups need at least 4"):
        presample_plan(PresampleConfig(n_presamples=6), 2)
    with pytest.raises(ConfigError, match="design groups"):
        preset("tiny", world=WorldConfig(object="ladle,rice_paddle"))


def test_a_mixed_cells_presamples_record_their_group(tmp_path: Path) -> None:
    store = RunStore(tmp_path)
    world = WorldConfig(object="ladle,rice_paddle")
    result = presample(
        store, seed=0, config=PresampleConfig(n_presamples=8), world=world, log=lambda _: None
    )
    pre = load_presample_set(result.version)
    assert pre.groups.tolist() == [0, 1, 0, 1, 0, 1, 0, 1]
    assert pre.optimum_groups.tolist() == [0, 1, 0, 1]
    # Each image is of its group's kind: the two kinds hang differently in camera 2, so the
    # images of one group are nearer each other than the other group's.
    means = pre.images.reshape(8, -1).astype(float)
    within = np.abs(means[0] - means[2]).mean() + np.abs(means[1] - means[3]).mean()
    across = np.abs(means[0] - means[1]).mean() + np.abs(means[2] - means[3]).mean()
    assert within < across


def test_a_one_group_cells_presamples_store_no_group(tmp_path: Path) -> None:
    """Group 0 is not written: the pre-samples of a single kind hash as before groups."""
    assert main(["presample", "--root", str(tmp_path), "--seed", "0", "--n_presamples", "6"]) == 0
    version = RunStore(tmp_path).latest("presamples")
    extras = _extras(version.path)
    assert extras and all("group" not in extra for extra in extras)
    assert load_presample_set(version).groups.tolist() == [0] * 6


def _extras(path: Path) -> list[dict]:
    view = open_presamples(path)
    return [json.loads(str(v)) for v in view.read_columns(["presample.extra"])["presample.extra"]]


def test_too_few_presamples_for_the_groups_is_exit_2(tmp_path: Path, capsys) -> None:
    args = ["presample", "--root", str(tmp_path), "--n_presamples", "6"]
    assert main([*args, "--world.object", "ladle,rice_paddle"]) == 2
    assert "design groups need" in capsys.readouterr().err
    assert RunStore(tmp_path).latest("presamples") is None


def test_a_mixed_cells_kinds_share_one_centre_unless_asked_for_the_nearest_group(
    tmp_path: Path,
) -> None:
    """A mixed cell through presample, collect and score: by default (one centre per size)
    each trial's stored S is Eq. 6 against one centre of both kinds' optimum pre-samples,
    recorded as "one"; `centres nearest_group` measures it against the nearest kind's centre
    instead, recorded as every version before the rule (no key)."""
    store, world = RunStore(tmp_path), WorldConfig(object="ladle,rice_paddle")
    quiet = lambda _line: None  # noqa: E731
    presample(store, seed=0, config=PresampleConfig(n_presamples=8), world=world, log=quiet)
    collect_config = CollectConfig(n_obj=3, max_attempts=8)
    trials = collect(
        store,
        episodes=2,
        seed=0,
        config=collect_config,
        world=world,
        policy=RandomPolicyConfig(),
        log=quiet,
    )
    config = SiameseConfig(pretrain_steps=5, train_steps=2, score_batch_size=8)
    sn, scored = score(store, seed=0, config=config, trials=trials.version, log=quiet)
    table = read_trial_table(scored.version.path)
    rows = np.flatnonzero(table[SUCCESS].astype(bool))
    assert len(rows) >= 2
    net, sn_config, _ = load_siamese(sn.version.path, "cpu")
    pre = load_presample_set(store.latest("presamples"))
    optimum = embed_images(net, pre.optimum_images, sn_config)
    points = embed_images(net, read_side_images(scored.version.path, rows), sn_config)
    norm, margin = DEFAULT_SCORING.norm, sn_config.margin  # the score stage's own
    nearest, nearest_D = grasp_scores(points, optimum, norm, margin, pre.optimum_groups)
    one_centre, one_centre_D = grasp_scores(points, optimum, norm, margin)
    assert np.allclose(table[SCORE][rows], one_centre, atol=1e-6)
    assert scored.version.config["centres"] == "one"  # what the default computes here
    # the distances, not S: the clip norm can map both to 0
    assert not np.allclose(nearest_D, one_centre_D, atol=1e-3)
    apart = ScoreConfig(centres="nearest_group")
    kinds = rescore(store, trials=scored.version, scoring=apart, log=quiet)
    assert "centres" not in kinds.version.config
    assert np.allclose(read_trial_table(kinds.version.path)[SCORE][rows], nearest, atol=1e-6)


def test_the_centres_rule_merges_kinds_and_keeps_sizes_apart() -> None:
    """Group index = kind x sizes + size (`group_of_slot`): one centre per size by default."""
    groups = np.array([0, 1, 2, 3, 4, 5])  # 2 kinds x 3 sizes
    assert ScoreConfig().groups(groups, n_sizes=3).tolist() == [0, 1, 2, 0, 1, 2]
    assert ScoreConfig(centres="nearest_group").groups(groups, 3).tolist() == groups.tolist()
    assert ScoreConfig(centres="one").groups(groups, 3) is None
    # Recorded by what it computes in the cell: kinds merged only where there are several.
    shapes = [(1, 1), (2, 1), (1, 3), (2, 3)]
    assert [ScoreConfig().in_effect(*c) for c in shapes] == [
        "nearest_group",
        "one",
        "nearest_group",
        "per_size",
    ]
    assert [ScoreConfig(centres="one").in_effect(*c) for c in shapes] == [
        "nearest_group",
        "one",
        "one",
        "one",
    ]
    assert {ScoreConfig(centres="nearest_group").in_effect(*c) for c in shapes} == {"nearest_group"}
    with pytest.raises(ConfigError):
        ScoreConfig(centres="own_kind")


def test_a_group_that_is_not_an_index_is_refused() -> None:
    side = np.zeros((4, 4, 3), np.uint8)
    row = {
        "presample.index": np.array([3]),
        "grasp.pose": np.zeros((1, 3), np.float32),
        "presample.optimal": np.array([True]),
        "presample.offset_cm": np.array([0.0], np.float32),
    }
    for bad in ('{"group": 1.5}', '{"group": -1.0}'):
        with pytest.raises(DatasetError, match="design group"):
            presample_from_row(row | {"presample.extra": np.array([bad])}, 0, side)
    back = presample_from_row(row | {"presample.extra": np.array(['{"group": 2.0}'])}, 0, side)
    assert (back.group, back.extra) == (2, {})
    record = PresampleRecord(0, side, (0.0, 0.0, 0.0), True, 0.0, extra={"group": 1.0})
    with pytest.raises(DatasetError, match="may not use the key"):
        presample_frame(record)
