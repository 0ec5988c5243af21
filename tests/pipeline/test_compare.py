"""`compare`: runs in worker processes give the figures of one process; intervals and n."""

import contextlib
import io
import json
import shutil

import pytest

from benchmarks import gather_compare
from siamgrasp.errors import DatasetError
from siamgrasp.pipeline.compare import (
    EVENTS_FILE,
    PAIRED,
    compare,
    gather,
    paired_difference,
    paired_markdown,
)
from siamgrasp.pipeline.run_config import preset


def test_compare_with_two_workers_matches_one(tmp_path, capfd) -> None:
    base = preset("tiny", n_env=2)
    designs = [("cylinder", "center")]
    one = compare(tmp_path / "one", base, designs=designs, seeds=[0, 1], log=lambda _: None)
    two = compare(
        tmp_path / "two", base, designs=designs, seeds=[0, 1], workers=2, log=lambda _: None
    )
    assert one == two
    # Silenced runs write nothing to stdout (`compare`'s result), in this process or a worker's.
    assert capfd.readouterr().out == ""
    entry = one["cylinder-center"]["proposed"]
    assert entry["cond1"]["n"] == 2 and entry["cond1"]["t"] > 12.0  # t(0.975, 1) = 12.7
    for run in entry["runs"]:
        low, high = run["cond1_wilson95"]
        assert 0.0 <= low <= run["cond1"] <= high <= 1.0
        assert 0.0 <= run["held_cond1"] <= 1.0
    saved = json.loads((tmp_path / "two" / "compare.json").read_text())
    assert saved == json.loads(json.dumps(two))
    assert "n=2" in (tmp_path / "two" / "table2.md").read_text()
    # The like-for-like figure: per seed, proposed minus baseline of that seed.
    paired = one["cylinder-center"][PAIRED]
    baseline = {r["seed"]: r["cond1"] for r in one["cylinder-center"]["baseline"]["runs"]}
    assert paired["seeds"] == [0, 1]
    assert paired["cond1"]["per_seed"] == [
        round(r["cond1"] - baseline[r["seed"]], 4) for r in entry["runs"]
    ]
    assert "proposed - baseline, cond. 1" in (tmp_path / "two" / "table2.md").read_text()
    # Algorithm 1 exploits: the share of SSD candidates per scene is recorded for each run.
    assert len(entry["runs"][0]["ssd_share_per_scene"]) == 2
    assert entry["runs"][0]["ssd_share_per_scene"][0] == 0.0  # no SSD before scene 1
    # The SN's collapse guard is counted per proposed run (these tiny SNs keep apart).
    assert [run["sn_updates_refused"] for run in entry["runs"]] == [0, 0]
    assert all(
        "sn_updates_refused" not in run for run in one["cylinder-center"]["baseline"]["runs"]
    )
    _gathering_again_gives_the_same_figures(tmp_path / "one", tmp_path / "fresh", one)


def _gathering_again_gives_the_same_figures(swept, fresh, summary) -> None:
    # A fresh checkout holds the events file, not the run directories: a run logged there
    # (a new seed) joins the runs gathered before, and the figures come out the same.
    fresh.mkdir()
    shutil.copy(swept / EVENTS_FILE, fresh / EVENTS_FILE)
    new_run = "cylinder-center/proposed/seed1"
    shutil.copytree(swept / new_run, fresh / new_run)
    assert gather(fresh) == summary
    assert (fresh / EVENTS_FILE).read_bytes() == (swept / EVENTS_FILE).read_bytes()
    # The script prints each method's runs (the paired difference is none of them).
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        gather_compare.main([str(fresh)])
    lines = printed.getvalue().splitlines()
    assert [line.split()[:2] for line in lines] == [
        ["cylinder-center", "baseline"],
        ["cylinder-center", "proposed"],
    ]
    lines = (fresh / EVENTS_FILE).read_text().splitlines()
    unnamed_first = [line for line in lines if '"method"' not in line][:1] + lines
    (fresh / EVENTS_FILE).write_text("\n".join(unnamed_first) + "\n")
    shutil.rmtree(fresh / "cylinder-center")
    with pytest.raises(DatasetError, match="names no run"):
        gather(fresh)


def test_the_paired_difference_uses_only_the_seeds_both_methods_ran() -> None:
    def runs(figures: dict[int, float]) -> dict:
        return {"runs": [{"seed": k, "cond1": v, "cond2": 1.0} for k, v in figures.items()]}

    paired = paired_difference(runs({0: 0.9, 1: 0.8, 2: 0.7}), runs({0: 0.5, 1: 0.8, 5: 0.0}))
    assert paired["seeds"] == [0, 1]
    assert paired["cond1"]["per_seed"] == [0.4, 0.0]
    assert paired["cond1"]["mean"] == pytest.approx(0.2) and paired["cond1"]["n"] == 2
    assert paired["cond1"]["low"] < 0.0 < paired["cond1"]["high"]  # t(0.975, 1) = 12.7
    assert paired["cond2"]["per_seed"] == [0.0, 0.0]


def test_one_paired_seed_is_shown_without_an_interval() -> None:
    def runs(figures: dict[int, float]) -> dict:
        return {"runs": [{"seed": k, "cond1": v, "cond2": 1.0} for k, v in figures.items()]}

    one = paired_difference(runs({0: 0.94}), runs({0: 0.67}))
    two = paired_difference(runs({0: 0.94, 1: 0.9}), runs({0: 0.67, 1: 0.8}))
    table = paired_markdown({"cylinder-right": {PAIRED: one}, "cylinder-left": {PAIRED: two}})
    left, right = table.splitlines()[2:]
    assert "| +27.0 (one seed) | +27 | n = 1: open |" in right
    assert "| +18.5 [" in left and "| +27, +10 |" in left
