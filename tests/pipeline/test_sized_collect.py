"""Sizes through the pipeline: a trial's `sim.object_index` tells its object's size (no new
column), condition (1) is measured against that size's design, and the evaluation figures
split per size."""

import functools

import numpy as np
import pytest
from test_mixed_collect import SINGLE_FIGURES, WatchedWorld, assert_rates_of, watched_collect

from siamgrasp.datasets import RunStore, read_trials
from siamgrasp.datasets.metrics import NO_KIND
from siamgrasp.pipeline.collect import CollectConfig
from siamgrasp.pipeline.evaluate import figures_of
from siamgrasp.robot import GraspOutcome
from siamgrasp.sim import WorldConfig
from siamgrasp.sim.config import size_of_slot
from siamgrasp.sim.objects import KINDS
from siamgrasp.viz.figures import object_label

SIZED = WorldConfig(sizes="0.7,1.3", optimum="left")


class SizedWorld(WatchedWorld):
    """The cell, noting before every grasp where each object's optimum lies by its pose and
    by the size its mass shows: the kind's design scaled by that size."""

    def __init__(self, config: WorldConfig) -> None:
        super().__init__(config)
        self.expected: list[dict[int, tuple[float, float]]] = []

    def grasp(self, x: float, y: float, theta: float) -> GraspOutcome:
        self.expected.append({i: self.expected_optimum(i) for i in self.object_indices_left})
        return super().grasp(x, y, theta)

    def expected_optimum(self, slot: int) -> tuple[float, float]:
        design = KINDS["cylinder"].design(self.config.optimum)
        b = self.model.body(f"obj{slot}").id
        rot = self.data.xmat[b].reshape(3, 3)[:2, :2]
        local = _size_by_mass(self, slot) * np.array([design.x, design.y])
        x, y = self.data.xpos[b][:2] + rot @ local
        return float(x), float(y)


@pytest.fixture(scope="module")
def sized_run(tmp_path_factory: pytest.TempPathFactory):
    store = RunStore(tmp_path_factory.mktemp("sizes"))
    config = CollectConfig(n_obj=3, max_attempts=6)
    return watched_collect(store, SIZED, config, 2, SizedWorld)


def _size_by_mass(world: WatchedWorld, slot: int) -> float:
    """The size the model holds in a slot, from its mass (scale cubed times the dowel's)."""
    return round(float(np.cbrt(world.mass(slot) / _mass_as_built())), 6)


@functools.cache
def _mass_as_built() -> float:
    return WatchedWorld(WorldConfig()).mass(0)


def test_records_object_index_names_the_size_and_its_design(sized_run) -> None:
    version, world = sized_run
    records = read_trials(version.path)
    assert len(records) == len(world.log) > 0
    sizes = set()
    for record, (on_table, _, outcome), expected in zip(
        records, world.log, world.expected, strict=True
    ):
        index = record.sim.object_index
        assert index == outcome.object_index and index in on_table
        assert size_of_slot(SIZED, index) == _size_by_mass(world, index)
        # Condition (1) was measured against that object's own size's design.
        assert record.sim.optimum_pose[:2] == pytest.approx(expected[index], abs=1e-6)
        sizes.add(size_of_slot(SIZED, index))
    assert sizes == {0.7, 1.3}  # seed 0 measures trials against both sizes


def test_figures_split_per_size(sized_run) -> None:
    version, world = sized_run
    records = read_trials(version.path)
    figures = figures_of(version, SIZED)
    assert set(figures) == SINGLE_FIGURES | {"per_size"}
    sizes = [f"{_size_by_mass(world, r.sim.object_index):g}" for r in records]
    assert set(figures["per_size"]) == set(sizes) == {"0.7", "1.3"} and NO_KIND not in sizes
    for size, rates in figures["per_size"].items():
        assert_rates_of([r for r, s in zip(records, sizes, strict=True) if s == size], rates)


def test_labels_name_sizes_other_than_the_objects_own() -> None:
    assert object_label({"object": "cylinder", "sizes": "0.7,1.3"}) == "cylinder (sizes 0.7,1.3)"
    assert object_label({"object": "cylinder", "optimum": "center", "sizes": "1"}) == "cylinder"
    assert object_label({"object": "cylinder"}) == "cylinder"
