"""`write_report` on a real run directory: the PNGs, report.md's provenance, Table II."""

import cv2
import numpy as np
import pytest
import viz_run_fixture as fixture
from rrd_reading import entity_paths

from siamgrasp.viz import write_recording, write_report
from siamgrasp.viz.report import FIG4, FIG5, FIG6, table2_markdown


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("viz-report") / "run"
    versions = fixture.build_run(root)
    return root, versions, write_report(root)


def _read_png(path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None, f"{path} is not a readable PNG"
    return image


@pytest.mark.parametrize(
    ("name", "min_height", "min_width"), [(FIG4, 500, 900), (FIG5, 400, 900), (FIG6, 800, 1000)]
)
def test_figures_are_pngs_with_content(report, name, min_height, min_width):
    root, _, path = report
    assert path == root / "report" / "report.md"
    image = _read_png(root / "report" / name)
    assert image.shape[0] >= min_height and image.shape[1] >= min_width
    ink = np.mean(np.any(image < 200, axis=2))  # share of non-white pixels: drawn, not blank
    assert 0.02 < ink < 0.9


def test_fig4_draws_each_method_in_its_colour(report):
    root, _, _ = report
    image = cv2.cvtColor(_read_png(root / "report" / FIG4), cv2.COLOR_BGR2RGB)
    for color in ((30, 90, 220), (220, 60, 40)):  # baseline, proposed (colors.SERIES order)
        assert np.all(image == color, axis=2).sum() > 200


def test_report_names_versions_and_seeds(report):
    _, versions, path = report
    text = path.read_text()
    for figure in (FIG4, FIG5, FIG6):
        assert f"]({figure})" in text
    fig6 = text.split("## Fig. 6")[1].split("##")[0]
    assert "trials@v3 (stage score, seed 13" in fig6
    assert "sn@v1 (stage score, seed 3" in fig6 and "presamples@v1 (stage presample, seed 7" in fig6
    assert "near optimum (|d| <= 1 cm): 2" in fig6
    assert "left of optimum (d < -1 cm): 1" in fig6 and "right of optimum (d > +1 cm): 1" in fig6
    fig5 = text.split("## Fig. 5")[1].split("##")[0]
    assert "trial 0 (scene 0), S=0.91, from trials@v1; no SSD candidates" in fig5
    assert "trial 4 (scene 1), S=0.84, from trials@v2" in fig5
    assert "seeds 0" in text.split("## Fig. 4")[1].split("##")[0]
    for info in versions.values():
        assert f"| {info.ref} ({info.kind}) | {info.stage} | {info.seed} |" in text


def test_table2_has_the_final_rates_of_metrics(report):
    _, _, path = report
    rows = [line for line in path.read_text().splitlines() if line.startswith("| cylinder")]
    assert rows == ["| cylinder | 84.5 | 94.5 | 97.0 | 98.0 | n/a | n/a |"]


def test_table2_averages_seeds_and_says_na_when_absent():
    events = [
        {"event": "eval", "method": "proposed", "ssd_iterations": 10, "cond1": 0.1, "seed": 0},
        {"event": "eval", "method": "proposed", "ssd_iterations": 20, "cond1": 0.9, "seed": 0},
        {"event": "eval", "method": "proposed", "ssd_iterations": 20, "cond1": 0.8, "seed": 1},
        {
            "event": "eval",
            "method": "baseline",
            "ssd_iterations": 20,
            "cond1": 0.5,
            "seed": 0,
            "object": "pen",
        },
    ]
    lines = table2_markdown(events, "cylinder").splitlines()
    assert lines[2:] == [
        # mean 85, s = 7.07, t(0.975, 1) = 12.71: half-width 63.5
        "| cylinder | n/a | 85.0 [21.5, 148.5], n=2 | n/a | n/a | n/a | n/a |",
        "| pen | 50.0 | n/a | n/a | n/a | n/a | n/a |",
    ]
    assert table2_markdown([], "ladle").splitlines()[2] == (
        "| ladle | n/a | n/a | n/a | n/a | n/a | n/a |"
    )


def test_a_bare_run_still_reports_and_records(tmp_path):
    """No SN, no pre-samples, no metrics: figures say so, Table II is n/a, the .rrd is lean."""
    root = tmp_path / "run"
    fixture.build_bare_run(root)
    text = write_report(root, tmp_path / "out").read_text()
    assert "| unknown object | n/a | n/a | n/a | n/a | n/a | n/a |" in text
    assert "`metrics.jsonl` has no evaluation events." in text
    assert "embedded by none" in text
    for name in (FIG4, FIG6):
        assert _read_png(tmp_path / "out" / name).shape[0] >= 200
    paths = entity_paths(write_recording(root, tmp_path / "bare.rrd"))
    assert not any(p.startswith(("/feature_space", "/metrics", "/train")) for p in paths)
    assert {"/camera1/image", "/camera2/image", "/scores/S"} <= paths
