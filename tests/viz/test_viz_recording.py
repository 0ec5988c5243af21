"""`write_recording` on a real run directory, checked by reading the .rrd back."""

import math
import uuid
from pathlib import Path

import cv2
import numpy as np
import pytest
import rerun as rr
import viz_run_fixture as fixture
from rerun.chunk import RrdReader
from rrd_reading import entity_paths, entity_rows

from siamgrasp.datasets import read_presamples, read_side_images, read_top_images, read_trial_table
from siamgrasp.errors import DatasetError
from siamgrasp.models.siamese import load_siamese
from siamgrasp.models.sn_training import embed_images
from siamgrasp.viz import write_recording

rr.set_strict_mode(True)  # a logging mistake raises instead of being logged and dropped


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("viz") / "run"
    versions = fixture.build_run(root)
    out = write_recording(root, root / "out" / "run.rrd")
    return root, versions, out


def _values(rrd, entity: str, column: str) -> list:
    return [row[column] for row in entity_rows(rrd, entity)]


def test_entities_and_blueprint(run):
    _, _, rrd = run
    expected = {
        "/camera1/image",
        "/camera1/grasp",
        "/camera2/image",
        "/scores/S",
        "/scores/y",
        "/trial/version",
        "/feature_space/trials",
        "/feature_space/presamples",
        "/feature_space/optimum_centre",
        "/metrics/cond1/baseline",
        "/metrics/cond1/proposed",
        "/metrics/cond2/baseline",
        "/metrics/cond2/proposed",
        "/train/loss/ssd",
        "/train/loss/sn",
        "/train/parts/ssd/L_pos",
        "/train/parts/sn/same",
    }
    assert entity_paths(rrd) - {"/__properties"} == expected  # no SSD: no candidates entity
    assert len(RrdReader(rrd).blueprints()) == 1


def test_one_image_per_trial_on_both_timelines(run):
    _, versions, rrd = run
    table = read_trial_table(versions["v3"].path)
    for entity in ("/camera1/image", "/camera2/image"):
        rows = entity_rows(rrd, entity)
        assert [r["trial"] for r in rows] == [0, 1, 2, 3, 4, 5]
        assert [r["scene"] for r in rows] == table["episode_index"].tolist() == [0, 0, 0, 1, 1, 1]


def test_images_are_the_datasets_pixels(run):
    _, versions, rrd = run
    path = versions["v3"].path
    for entity, read in (("/camera1/image", read_top_images), ("/camera2/image", read_side_images)):
        stored = read(path)
        for k, row in enumerate(entity_rows(rrd, entity)):
            assert row["EncodedImage:media_type"] == ["image/png"]
            png = np.frombuffer(bytes(row["EncodedImage:blob"][0]), np.uint8)
            decoded = cv2.cvtColor(cv2.imdecode(png, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
            np.testing.assert_array_equal(decoded, stored[k])


def test_scores_and_labels_equal_the_dataset(run):
    _, versions, rrd = run
    table = read_trial_table(versions["v3"].path)
    scores = [v[0] for v in _values(rrd, "/scores/S", "Scalars:scalars")]
    labels = [v[0] for v in _values(rrd, "/scores/y", "Scalars:scalars")]
    np.testing.assert_array_equal(np.float32(scores), table["grasp.score"])
    assert scores == pytest.approx(fixture.SCORES, abs=1e-6)
    assert labels == [float(y) for y in fixture.LABELS]


def test_grasp_outline_computed_by_hand(run):
    _, _, rrd = run
    rows = entity_rows(rrd, "/camera1/grasp")
    # Trial 2: box (32, 32, 16, 4, -pi/4). Half w edge u = 8 (cos, sin)(-pi/4) = (5.657, -5.657),
    # half h edge v = 2 (-sin, cos)(-pi/4) = (1.414, 1.414); corners c-u-v, c+u-v, c+u+v, c-u+v.
    a, b = 8 / math.sqrt(2), 2 / math.sqrt(2)
    expected = [
        (32 - a - b, 32 + a - b),
        (32 + a - b, 32 - a - b),
        (32 + a + b, 32 - a + b),
        (32 - a + b, 32 + a + b),
        (32 - a - b, 32 + a - b),
    ]
    np.testing.assert_allclose(rows[2]["LineStrips2D:strips"][0], expected, atol=1e-4)
    np.testing.assert_allclose(expected[0], (24.929, 36.243), atol=1e-3)
    assert rows[2]["LineStrips2D:labels"] == ["success, S=0.35"]
    # Colours are packed RGBA: green for successes, red for the two failures.
    green, red = 0x28B43CFF, 0xDC2828FF
    assert [r["LineStrips2D:colors"][0] for r in rows] == [green, red, green, green, green, red]


def test_each_trial_names_the_version_that_first_held_it(run):
    _, _, rrd = run
    texts = [t[0] for t in _values(rrd, "/trial/version", "TextDocument:text")]
    refs = [t.split(" ")[0] for t in texts]
    assert refs == ["trials@v1"] * 3 + ["trials@v2"] * 3
    assert "seed 11" in texts[0] and "seed 12" in texts[3]


def test_feature_space_holds_the_sn_embeddings(run):
    _, versions, rrd = run
    net, cfg, _ = load_siamese(versions["sn"].path)
    success = np.flatnonzero(read_trial_table(versions["v3"].path)["grasp.success"])
    expected = embed_images(net, read_side_images(versions["v3"].path, success), cfg)
    rows = entity_rows(rrd, "/feature_space/trials")
    assert [r["trial"] for r in rows] == success.tolist() == [0, 2, 3, 4]
    got = np.array([r["Points2D:positions"][0] for r in rows])
    np.testing.assert_allclose(got, expected, atol=1e-6)
    presamples = read_presamples(versions["presamples"].path)
    expected_pre = embed_images(net, np.stack([p.image_side for p in presamples]), cfg)
    (static,) = entity_rows(rrd, "/feature_space/presamples")
    np.testing.assert_allclose(static["Points2D:positions"], expected_pre, atol=1e-6)
    (centre,) = entity_rows(rrd, "/feature_space/optimum_centre")
    optimal = [p.optimal for p in presamples]
    np.testing.assert_allclose(centre["Points2D:positions"][0], expected_pre[optimal].mean(0))


def test_metrics_on_their_timelines(run):
    _, _, rrd = run
    rows = entity_rows(rrd, "/metrics/cond1/proposed")
    assert [r["Scalars:scalars"][0] for r in rows] == [0.5, 0.945]
    assert [r["ssd_iteration"] for r in rows] == [50, 100]
    assert [r["trial"] for r in rows] == [2, 5]  # after the last trial of scenes 0 and 1
    losses = entity_rows(rrd, "/train/loss/ssd")
    assert [(r["ssd_iteration"], r["Scalars:scalars"][0]) for r in losses] == [
        (50, 3.0),
        (100, 2.0),
    ]
    assert "trial" not in losses[0]  # training events are not placed on the trial timeline


def test_recording_id_comes_from_the_trials_content(run):
    _, versions, rrd = run
    (store,) = RrdReader(rrd).recordings()
    digest = versions["v3"].content_hash.split(":")[-1]
    assert store.recording_id == str(uuid.UUID(hex=digest[:32]))


def test_a_run_without_trials_is_a_one_line_error(tmp_path):
    with pytest.raises(DatasetError, match="no trials dataset"):
        write_recording(tmp_path, tmp_path / "x.rrd")


def test_run_logs_live_after_every_scene(tmp_path: Path) -> None:
    """`run(on_scene=...)` refreshes a stream as the run grows (here a saved one, not a viewer)."""
    import rerun as rr

    from siamgrasp.pipeline.run import run
    from siamgrasp.pipeline.run_config import preset
    from siamgrasp.viz import log_run

    out = tmp_path / "live.rrd"
    rec = rr.RecordingStream("siamgrasp-live-test")
    rec.save(out)
    seen: list[int] = []

    def on_scene(state) -> None:
        log_run(rec, tmp_path / "run")
        seen.append(state.trials.version)

    with rec:
        run(
            tmp_path / "run", preset("tiny", n_env=2), seed=1, log=lambda _: None, on_scene=on_scene
        )
    assert len(seen) == 2 and seen[0] < seen[1]
    paths = entity_paths(out)
    assert {"/camera1/image", "/camera2/image", "/scores/S"} <= paths
