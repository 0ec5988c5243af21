"""The ablation ladder's mechanics at a tiny size: every rung runs, shares its trial set, and
reports the figures the README table needs."""

import dataclasses
import json

import pytest

import benchmarks.bench_ladder as bench
from benchmarks.gather_ladder import gather
from siamgrasp.datasets import RunStore
from siamgrasp.errors import ConfigError
from siamgrasp.models.siamese import SiameseConfig
from siamgrasp.pipeline.compare import design_config
from siamgrasp.pipeline.presample import PresampleConfig
from siamgrasp.pipeline.run_config import MEDIUM
from siamgrasp.worlds import DEFAULT_WORLD, in_world


def test_ladder_runs_every_rung_on_one_trial_set(tmp_path) -> None:
    settings = bench.LadderSettings(
        scenes=2,
        online_scenes=2,
        n_obj=2,
        iterations=4,
        eval_trials_per_setup=1,
        sn=SiameseConfig(pretrain_steps=3, train_steps=2, batch_pairs=8),
        presample=PresampleConfig(n_presamples=6),
    )
    online = tmp_path / "compare"
    record = bench.ladder(tmp_path / "runs", settings, workers=1, online_root=online)
    # R11 and R5 are compare's proposed and baseline runs; the rest are named by what departs.
    runs = sorted(p.name for p in (online / "cylinder-center").iterdir())
    assert runs == [
        "alpha_only",
        "baseline",
        "baseline-no-d1",
        "baseline-optimum-d1",
        "proposed",
        "proposed-no-d1",
        "proposed-optimum-d1",
        "proposed-oracle-no-d1",
        "proposed-oracle-position-no-d1",
        "score_only",
    ]
    assert (online / "cylinder-center" / "proposed-no-d1" / "seed0" / "metrics.jsonl").is_file()
    rungs = record["rungs"]
    assert list(rungs) == list(bench.RUNGS)
    for rung in rungs.values():
        assert rung["eval_trials"] == 5  # 1..5 objects x 1 trial
        assert 0.0 <= rung["cond1"] <= rung["cond2"] <= 1.0
        low, high = rung["cond1_wilson95"]
        assert 0.0 <= low <= rung["cond1"] <= high <= 1.0
    # R1-R3 train on the same random trial set (one content hash), R0 on oracle grasps.
    shared = {rungs[r]["trial_set"]["content_hash"] for r in ("R1", "R2", "R3", "R10")}
    assert len(shared) == 1
    # R9's D1 is the pre-samples alone; R10 and R11 add them to R2's and R4's.
    assert "trial_set" not in rungs["R9"]
    (alone,) = RunStore(tmp_path / "runs" / "R9").versions("ssd", kind="checkpoint")
    assert [i["name"] for i in alone.inputs] == ["presamples"]
    d1_run = RunStore(online / "cylinder-center" / "proposed" / "seed0")
    assert all(
        "presamples" in {i["name"] for i in c.inputs} for c in d1_run.versions("ssd", "checkpoint")
    )
    assert rungs["R0"]["trial_set"]["content_hash"] not in shared
    assert -1.0 <= rungs["R2"]["sn_ranking"]["spearman_S_position_error"] <= 1.0
    assert len(rungs["R4"]["ssd_share_per_scene"]) == 2
    assert rungs["R4"]["ssd_share_per_scene"][0] == 0.0  # no SSD exists for scene 0
    table = bench.table_markdown(record)
    assert table.count("\n") == 1 + len(bench.RUNGS)
    # R6 trains on the trial set the online proposed run collected, scored as it scored it.
    from_run = online / "cylinder-center" / "proposed-no-d1" / "seed0"
    offline = bench.ladder(
        tmp_path / "runs", dataclasses.replace(settings, from_run=str(from_run)), ["R6"]
    )["rungs"]["R6"]
    assert offline["trial_set"]["content_hash"] == rungs["R4"]["trial_set"]["content_hash"]
    assert offline["eval_trials"] == 5
    # gather_ladder groups records by rung and design, over their seeds.
    (tmp_path / "records").mkdir()
    (tmp_path / "records" / "seed0.json").write_text(json.dumps(record))
    groups = gather([tmp_path / "records"])
    assert sorted(groups) == sorted(f"{r} center" for r in bench.RUNGS)
    assert groups["R7 center"]["cond1"]["mean"] == rungs["R7"]["cond1"]
    assert groups["R7 center"]["runs"][0]["seed"] == 0


def test_online_rungs_r11_and_r5_are_compares_medium_runs() -> None:
    """So `--online-root` on a compare's root reuses its seed runs, and the other way round."""
    medium = in_world(MEDIUM, DEFAULT_WORLD)  # compare's runs are in the default world
    for rung, method in (("R11", "proposed"), ("R5", "baseline")):
        compared = design_config(medium, "cylinder", "center", method, sequential=True)
        assert bench.online_config(rung, bench.LadderSettings()) == compared
    for rung in ("R4", "R12"):  # without d': the proposed and the baseline
        assert bench.online_config(rung, bench.LadderSettings()).train_ssd.with_presamples is False
    # R13 / R14 each keep one of Eq. 1-2's feedbacks, d' in D1 as in R11.
    for rung, method in (("R13", "score_only"), ("R14", "alpha_only")):
        config = bench.online_config(rung, bench.LadderSettings())
        assert (config.method, config.train_ssd.with_presamples) == (method, True)
    # R15 / R16: D1 begins as the optimum pre-samples alone, the one change from R5 / R11.
    for rung, like in (("R15", "R5"), ("R16", "R11")):
        config = bench.online_config(rung, bench.LadderSettings())
        assert config.train_ssd.presamples_in_d1 == "optimum"
        assert dataclasses.replace(
            config, train_ssd=dataclasses.replace(config.train_ssd, presamples_in_d1="all")
        ) == bench.online_config(like, bench.LadderSettings())


def test_ladder_options_set_the_cell_and_the_sns_of_every_rung() -> None:
    cell = bench.cell_options(
        ["--world.optimum", "left", "--sn.teaching_rule", "per_picture"], "center"
    )
    assert (cell.world.optimum, cell.sn.teaching_rule) == ("left", "per_picture")
    assert cell.sn.train_steps == bench.LadderSettings.sn.train_steps  # the rest as before
    assert bench.cell_options([], "right").world.optimum == "right"
    with pytest.raises(ConfigError):
        bench.cell_options(["--bad", "1"], "center")
