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
    model, cfg = ssd.load_ssd(versions["ssd"].path)
    rows = entity_rows(rrd, "/camera1/candidates")
    images = read_top_images(versions["v1"].path)
    assert [r["trial"] for r in rows] == [0, 1, 2]
    for row, image in zip(rows, images, strict=True):
        found = sorted(ssd.predict(model, image, cfg), key=lambda c: -c.conf)
        assert len(found) == 3  # conf_threshold 0: max_candidates boxes
        expected = [box_outline(c.box) for c in found]
        np.testing.assert_allclose(row["LineStrips2D:strips"], expected, atol=1e-3)
        assert row["LineStrips2D:labels"] == [f"{k + 1}: s={c.s:.2f}" for k, c in enumerate(found)]


def test_fig5_names_the_checkpoint(run):
    root, _ = run
    report = write_report(root, root / "report").read_text()
    assert "candidates of ssd@v1" in report
