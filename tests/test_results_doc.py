"""docs/results.md is generated from benchmarks/results/ by benchmarks/results_doc.py: it is
current, a like-for-like Table II folder is picked up first with its command, commit and
machine, the earlier tables' columns say what their D1 held, and bad folders are refused."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load_generator():
    spec = importlib.util.spec_from_file_location(
        "results_doc", ROOT / "benchmarks" / "results_doc.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


results_doc = _load_generator()
HEADER = "| Object | Baseline, cond. 1 (%) | Proposed, cond. 1 (%) | Baseline, cond. 2 (%) |"
ROW = "| cylinder | 80.0 [70.0, 90.0], n=5 | 90.0 [85.0, 95.0], n=5 | 99.0 [98.0, 100.0], n=5 |"


def _folder(results: Path, name: str, settings: dict | None, figure: bool = False) -> Path:
    folder = results / name
    folder.mkdir(parents=True)
    (folder / "table2.md").write_text(f"{HEADER}\n|---|---|---|---|\n{ROW}\n")
    if settings is not None:
        (folder / "settings.json").write_text(json.dumps(settings))
    if figure:
        (folder / "fig4_compare.png").write_bytes(b"\x89PNG\r\n")
    return folder


FAIR = {"command": "siamgrasp compare --preset medium", "commit": "abc1234", "machine": "H100"}
OLD = {"command": "siamgrasp run --preset paper", "code": "def5678", "machine": "2 cores"}


def test_docs_results_md_is_the_generators_output():
    page = ROOT / "docs" / "results.md"
    assert page.read_text() == results_doc.render(), "run python -m benchmarks.results_doc"


def test_a_like_for_like_folder_comes_first_with_its_command_commit_and_machine(tmp_path):
    results = tmp_path / "results"
    _folder(results, "compare_medium/old", OLD | {"presamples_in_d1": ["proposed"]})
    _folder(results, "table2/medium_soft_two_views", FAIR, figure=True)
    text = results_doc.render(results, tmp_path / "docs" / "results.md")
    fair, superseded = text.split("## Earlier tables")
    assert "`table2/medium_soft_two_views/`" in fair and "compare_medium/old" not in fair
    assert "command: `siamgrasp compare --preset medium`" in fair
    assert "commit: abc1234" in fair and "machine: H100" in fair
    assert "](../results/table2/medium_soft_two_views/fig4_compare.png)" in fair
    assert HEADER in fair  # both methods had d': the columns keep their names
    assert "No like-for-like table" not in fair
    assert "commit: def5678" in superseded  # `code` is read as the commit
    assert "| Baseline without d' (superseded), cond. 1 (%) | Proposed, cond. 1 (%) |" in superseded
    assert "measures d' in D1, not Eq. 1-2's feedback" in superseded


def test_a_paired_switch_is_shown_after_the_tables_with_its_settings(tmp_path):
    results = tmp_path / "results"
    _folder(results, "table2/medium_soft_two_views", FAIR)
    switch = results / "table2" / "switches" / "precision"
    switch.mkdir(parents=True)
    (switch / "paired.md").write_text("bf16 against fp32\n\n| seed | bf16 |\n|---|---|\n")
    (switch / "paired.json").write_text(json.dumps({"machine": {"cpus": 2}}))
    (switch / "settings.json").write_text(json.dumps(FAIR | {"commit": "0123abc"}))
    text = results_doc.render(results, tmp_path / "docs" / "results.md")
    fair, superseded = text.split("## Earlier tables")
    tables, switches = fair.split("## Switches, like for like")
    assert "precision" not in superseded  # after the like-for-like tables, before the rest
    assert "`table2/medium_soft_two_views/`" in tables
    assert "### `table2/switches/precision/`" in switches and "bf16 against fp32" in switches
    assert "commit: 0123abc" in switches and "machine: 2 cores" in switches
    assert "paired.json" not in text  # shown as its table, not listed as a record


def test_without_a_like_for_like_folder_the_page_says_so(tmp_path):
    results = tmp_path / "results"
    _folder(results, "compare_medium/old", OLD)
    text = results_doc.render(results, tmp_path / "results.md")
    assert "No like-for-like table is recorded yet" in text
    assert "| Proposed without d', cond. 1 (%) |" in text


def test_a_parents_settings_json_serves_its_subfolders(tmp_path):
    results = tmp_path / "results"
    parent = results / "norm_clip_medium"
    parent.mkdir(parents=True)
    (parent / "settings.json").write_text(json.dumps(OLD))
    _folder(results, "norm_clip_medium/cell", None)
    assert "commit: def5678" in results_doc.render(results, tmp_path / "results.md")


@pytest.mark.parametrize(
    "settings, message",
    [
        (None, "without a settings.json"),
        ({"command": "x", "commit": "y"}, "no machine"),
        (FAIR | {"presamples_in_d1": ["oracle"]}, "not a method"),
    ],
)
def test_a_bad_folder_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, settings, message):
    results = tmp_path / "results"
    _folder(results, "table2/paper_soft_two_views", settings)
    out = tmp_path / "docs" / "results.md"
    assert results_doc.main(["--results", str(results), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_check_says_whether_the_page_is_current(tmp_path, capsys):
    results = tmp_path / "results"
    _folder(results, "table2/medium_soft_two_views", FAIR)
    out = tmp_path / "results.md"
    args = ["--results", str(results), "--out", str(out)]
    assert results_doc.main([*args, "--check"]) == 1
    assert results_doc.main(args) == 0
    assert results_doc.main([*args, "--check"]) == 0
    out.write_text(out.read_text() + "edited by hand\n")
    assert results_doc.main([*args, "--check"]) == 1
    assert "stale" in capsys.readouterr().err
