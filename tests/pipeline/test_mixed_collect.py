"""Mixed scenes through the pipeline: records tell the kinds apart by `sim.object_index`
(no new column), evaluation figures split per kind, Table II names the mix."""

from pathlib import Path

import numpy as np
import pytest

from siamgrasp.datasets import RunStore, read_trials
from siamgrasp.datasets.metrics import EVAL_EVENT, NO_KIND, PER_KIND
from siamgrasp.pipeline.collect import CollectConfig, collect
from siamgrasp.pipeline.compare import parse_designs, summarise
from siamgrasp.pipeline.evaluate import figures_of
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.robot import GraspOutcome
from siamgrasp.robot.conditions import STRICT_POSITION_CM
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.config import kind_of_slot
from siamgrasp.viz.figures import object_label
from siamgrasp.viz.report import table2_markdown

MIX = WorldConfig(object="ladle,rice_paddle")
SINGLE_FIGURES = {
    "trials",
    "cond1",
    "cond2",
    "per_setup",
    "position_ok",
    "angle_ok",
    "median_position_error_cm",
    "median_angle_error_deg",
    "held_cond1",
    "held_position_ok",
    "held_angle_ok",
}


class WatchedWorld(PickingWorld):
    """The cell, noting for every grasp which slots were on the table and which it removed,
    and the mass of each slot's body: what the model holds there, not what kind_of_slot says."""

    def __init__(self, config: WorldConfig) -> None:
        super().__init__(config)
        self.log: list[tuple[set[int], set[int], GraspOutcome]] = []

    def grasp(self, x: float, y: float, theta: float) -> GraspOutcome:
        before = set(self.object_indices_left)
        outcome = super().grasp(x, y, theta)
        self.log.append((before, before - set(self.object_indices_left), outcome))
        return outcome

    def mass(self, slot: int) -> float:
        return float(self.model.body_mass[self.model.body(f"obj{slot}").id])


def assert_rates_of(records, rates: dict) -> None:
    """One group's figures (a kind of a mix, a size) are those of its own trials."""
    assert rates["trials"] == len(records)
    assert rates["cond2"] == pytest.approx(np.mean([r.success for r in records]))
    assert rates["cond1"] == pytest.approx(np.mean([r.success and r.sim.strict for r in records]))
    errors = [r.sim.position_error_cm for r in records]
    assert rates["median_position_error_cm"] == pytest.approx(np.median(errors), abs=1e-5)
    near = [r.success and r.sim.position_error_cm <= STRICT_POSITION_CM for r in records]
    assert rates["position_ok"] == pytest.approx(np.mean(near))


def collect_scenes(store, world, config, episodes, make_robot=PickingWorld):
    """`collect` with seed 0 and the default random policy, quietly."""
    return collect(
        store,
        episodes=episodes,
        seed=0,
        config=config,
        world=world,
        policy=RandomPolicyConfig(),
        make_robot=make_robot,
        log=lambda _: None,
    )


def watched_collect(store, world, config, episodes, watched=WatchedWorld):
    """`collect_scenes` on one `watched` cell: (the trials version, that cell)."""
    worlds: list[WatchedWorld] = []

    def make_robot(world_config: WorldConfig) -> WatchedWorld:
        worlds.append(watched(world_config))
        return worlds[-1]

    result = collect_scenes(store, world, config, episodes, make_robot)
    (cell,) = worlds
    return result.version, cell


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory: pytest.TempPathFactory):
    store = RunStore(tmp_path_factory.mktemp("mix"))
    return watched_collect(store, MIX, CollectConfig(n_obj=4, max_attempts=10), 2)


def _kind_by_mass(world: WatchedWorld, slot: int) -> str:
    masses = {k: WatchedWorld(WorldConfig(object=k)).mass(0) for k in MIX.kinds}
    (kind,) = [k for k, m in masses.items() if np.isclose(m, world.mass(slot), rtol=1e-9)]
    return kind


def test_records_object_index_names_the_kind_the_world_grasped(mixed_run) -> None:
    version, world = mixed_run
    records = read_trials(version.path)
    assert len(records) == len(world.log) > 0
    picked_kinds = set()
    for record, (on_table, removed, outcome) in zip(records, world.log, strict=True):
        index = record.sim.object_index
        assert index == outcome.object_index and index in on_table
        kind = kind_of_slot(MIX, index)
        assert kind == _kind_by_mass(world, index)
        if record.success:
            assert removed == {index}  # the object the world took off the table
            picked_kinds.add(kind)
        else:
            assert not removed
    assert picked_kinds == set(MIX.kinds)  # seed 0 picks each kind in its two scenes


def test_figures_split_a_mix_per_kind(mixed_run) -> None:
    version, world = mixed_run
    records = read_trials(version.path)
    figures = figures_of(version, MIX)
    assert set(figures) == SINGLE_FIGURES | {"per_kind"}
    per_kind = figures["per_kind"]
    kinds = [_kind_by_mass(world, r.sim.object_index) for r in records]
    assert set(per_kind) == set(kinds) == set(MIX.kinds) and NO_KIND not in per_kind
    assert sum(v["trials"] for v in per_kind.values()) == figures["trials"] == len(records)
    for kind, rates in per_kind.items():
        assert_rates_of([r for r, k in zip(records, kinds, strict=True) if k == kind], rates)


def test_single_kind_figures_keep_their_keys(tmp_path: Path) -> None:
    world = WorldConfig()
    result = collect_scenes(RunStore(tmp_path), world, CollectConfig(n_obj=1, max_attempts=3), 1)
    assert set(figures_of(result.version, world)) == SINGLE_FIGURES


def test_table2_names_the_mix() -> None:
    assert object_label({"object": "ladle,rice_paddle", "optimum": "center"}) == (
        "ladle and rice paddle"
    )
    assert object_label({"object": "cylinder", "optimum": "left"}) == "cylinder (left optimum)"
    events = [
        {"event": EVAL_EVENT, "object": o, "optimum": "center", "method": m, "seed": 0,
         "ssd_iterations": 10, "cond1": c, "cond2": 0.9, "held_cond1": c}
        for o, c in (("ladle", 0.5), ("ladle,rice_paddle", 0.25))
        for m in ("baseline", "proposed")
    ]  # fmt: skip
    rows = table2_markdown(events, default_object="cylinder").splitlines()
    assert [r.split(" | ")[0] for r in rows[2:]] == ["| ladle", "| ladle and rice paddle"]
    assert rows[3].split(" | ")[1] == "25.0"


def mixed_eval_events() -> list[dict]:
    """Two runs' final evaluations of the mix with their per-kind figures (a run's own name
    their scene); seed 1 never met a rice paddle, one trial of seed 0 was against no object."""
    per_kind = [
        {"ladle": {"cond1": 0.5, "cond2": 1.0, "held_cond1": 0.5, "trials": 60},
         "rice_paddle": {"cond1": 0.1, "cond2": 0.9, "held_cond1": 0.2, "trials": 39},
         NO_KIND: {"cond1": 0.0, "cond2": 0.0, "trials": 1}},
        {"ladle": {"cond1": 0.3, "cond2": 1.0, "held_cond1": 0.4, "trials": 100}},
    ]  # fmt: skip
    return [
        {"event": EVAL_EVENT, "object": "ladle,rice_paddle", "optimum": "center",
         "method": "proposed", "seed": seed, "scene": 0, "ssd_iterations": 10, "trials": 100,
         "cond1": 0.3 + 0.1 * seed, "cond2": 0.95, "held_cond1": 0.35, PER_KIND: kinds}
        for seed, kinds in enumerate(per_kind)
    ]  # fmt: skip


def test_table2_has_a_row_per_kind_of_the_mix() -> None:
    rows = table2_markdown(mixed_eval_events(), default_object="cylinder").splitlines()[2:]
    cells = {r.split(" | ")[0].removeprefix("| "): r.split(" | ")[2] for r in rows}
    assert list(cells) == [
        "ladle and rice paddle",
        "ladle and rice paddle: ladle",
        "ladle and rice paddle: rice paddle",
    ]  # the trial against no object makes no row
    assert (
        cells["ladle and rice paddle: ladle"].startswith("40.0 [")
        and "n=2" in cells["ladle and rice paddle: ladle"]
    )
    assert cells["ladle and rice paddle: rice paddle"] == "10.0"  # one seed met a paddle


def test_compare_summarises_each_kind_of_the_mix_over_seeds() -> None:
    entry = summarise(mixed_eval_events())["ladle,rice_paddle-center"]["proposed"]
    assert entry["cond1"]["n"] == 2 and entry["cond1"]["mean"] == pytest.approx(0.35)
    assert set(entry[PER_KIND]) == {"ladle", "rice_paddle"}
    ladle, paddle = entry[PER_KIND]["ladle"], entry[PER_KIND]["rice_paddle"]
    assert ladle["cond1"]["n"] == 2 and ladle["cond1"]["mean"] == pytest.approx(0.4)
    assert paddle["cond1"] == {"mean": 0.1, "low": 0.1, "high": 0.1, "n": 1, "t": None}
    assert "position_ok" not in paddle  # a figure no run has is left out, not 0


def test_compare_joins_a_mix_with_plus() -> None:
    designs = parse_designs("cylinder,ladle+rice_paddle", "center,left")
    assert designs == [
        ("cylinder", "center"),
        ("cylinder", "left"),
        ("ladle,rice_paddle", "center"),
    ]
