"""SSD candidates in the recording and in Fig. 5, re-predicted by the checkpoint a trial names."""

import numpy as np
import pytest
import viz_run_fixture as fixture
from rrd_reading import entity_rows

from siamgrasp.datasets import read_top_images
from siamgrasp.viz import write_recording, write_report
from siamgrasp.viz.geometry import box_outline

ssd = pytest.importorskip("siamgrasp.models.ssd")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("viz-ssd") / "run"
    return root, fixture.build_ssd_run(root)


def test_candidates_are_the_ssd_predictions_ranked_by_conf(run):
    root, versions = run
    rrd = write_recording(root, root / "run.rrd")
    model, cfg = ssd.load_ssd(versions["ssd2"].path)
    rows = entity_rows(rrd, "/camera1/candidates")
    images = read_top_images(versions["v2"].path)
    # Only scene 1 (trials 3-5) was collected with an SSD: trials@v2 names ssd@v2.
    assert [r["trial"] for r in rows] == [3, 4, 5]
    for row, image in zip(rows, images[3:], strict=True):
        found = sorted(ssd.predict(model, image, cfg), key=lambda c: -c.conf)
        assert len(found) == 3  # conf_threshold 0: max_candidates boxes
        expected = [box_outline(c.box) for c in found]
        np.testing.assert_allclose(row["LineStrips2D:strips"], expected, atol=1e-3)
        assert row["LineStrips2D:labels"] == [f"{k + 1}: s={c.s:.2f}" for k, c in enumerate(found)]


def test_eval_event_of_the_evaluate_stage_is_placed_by_provenance(run):
    root, _ = run
    rrd = write_recording(root, root / "run2.rrd")
    (row,) = entity_rows(rrd, "/metrics/standalone/cond1/proposed")  # not the run's own
    # ssd@v2: 50 + 30 iterations, trained on trials@v1 (scene 0, whose last trial is 2).
    assert (row["ssd_iteration"], row["scene"], row["trial"]) == (80, 0, 2)
    assert row["Scalars:scalars"] == [0.6]


def test_report_names_the_checkpoint_and_shows_the_standalone_evaluation_apart(run):
    """The evaluate stage's event is no run's own: it is listed with its provenance, and
    Table II (the run's evaluations) stays empty."""
    root, _ = run
    report = write_report(root, root / "report").read_text()
    assert "trial 3 (scene 1), S=0.00, from trials@v2; candidates of ssd@v2" in report
    assert "trial 0 (scene 0), S=0.00, from trials@v1; no SSD candidates" in report
    assert "| cylinder (left optimum) | n/a | n/a | n/a | n/a | n/a | n/a |" in report
    standalone = report.split("## Standalone evaluations")[1].split("##")[0]
    assert "| eval@v1 | ssd@v2 | 41 | 80 | 60.0 | 90.0 | 3 |" in standalone
