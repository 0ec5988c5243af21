"""`siamgrasp viz`: a Rerun recording (.rrd) of a run's trial history, made from its versions.

Timelines: `trial` (global frame index of the latest trials version), `scene` (its episode),
and `ssd_iteration` / `sn_iteration` for training and evaluation events of metrics.jsonl.

Entities (per trial unless said otherwise):
- `camera1/image`, `camera2/image`: image1 and image2 as lossless PNG;
- `camera1/grasp`: outline of the tried grasp, green on success, red on failure, labelled
  with S; `camera1/candidates`: the SSD's candidates, numbered by conf, with their s (only
  when the trial's version names an SSD checkpoint, see candidates.py);
- `scores/S`, `scores/y` (y = -1: unscored), `trial/version`: the version that first held it;
- `feature_space/trials`: the latest SN's 2-D embedding of each successful trial, coloured by
  S (the blueprint keeps every point up to the time cursor, so the cloud grows);
  `feature_space/presamples` and `feature_space/optimum_centre` (static);
- `metrics/cond1/<method>`, `metrics/cond2/<method>`, `train/loss/<model>`,
  `train/parts/<model>/<term>` from metrics.jsonl.
"""

import subprocess
import sys
import uuid
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from siamgrasp.datasets import RunStore, read_side_images, read_top_images
from siamgrasp.datasets.features import BOX, EPISODE_INDEX, LABEL, SCORE
from siamgrasp.datasets.features import SUCCESS as SUCCESS_COLUMN
from siamgrasp.datasets.metrics import COLLECT_EVENT, EVAL_EVENT, TRAIN_EVENT, standalone
from siamgrasp.models.grasp_score import optimum_centres
from siamgrasp.viz.candidates import CandidatePredictor, Candidates
from siamgrasp.viz.colors import CANDIDATE, FAILURE, OPTIMUM, SUBOPTIMUM, SUCCESS, score_colors
from siamgrasp.viz.geometry import box_outline
from siamgrasp.viz.run_data import (
    TrialHistory,
    batches,
    describe,
    embed,
    embed_trials,
    load_history,
    load_run,
)

APPLICATION_ID = "siamgrasp"
# Feature-space point sizes in screen points, so that they read at any zoom: trials, the
# pre-samples drawn under them, the optimum centre above all.
TRIAL_RADIUS, PRESAMPLE_RADIUS, CENTRE_RADIUS = (rr.Radius.ui_points(r) for r in (4.0, 6.0, 8.0))


def write_recording(root: Path, out: Path, *, spawn: bool = False, serve: bool = False) -> Path:
    """Write the Rerun recording of run directory `root` to `out` (.rrd); returns `out`.

    `spawn` then opens it in the native viewer, `serve` in the web viewer (this call then
    blocks until the viewer process ends). Raises DatasetError when `root` has no trials.
    """
    store = RunStore(Path(root))
    history = load_history(store)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = _open_stream(history, out)
    with rec:  # leaving the block finalizes the file (footer and manifest)
        log_run(rec, store.root)
    if spawn or serve:
        _open_viewer(out, serve)
    return out


def log_run(rec: rr.RecordingStream, root: Path) -> None:
    """Log run directory `root`'s trial history and metrics into the stream `rec`.

    Called once for a file, or after every scene on a live stream (`live_stream`): each call
    logs the whole history again at the same timeline positions, so the viewer shows the run
    as it grows.
    """
    run = load_run(RunStore(Path(root)))
    _log_presamples(rec, run.sn, run.presamples)
    _log_trials(rec, run.store, run.history, run.sn)
    _log_metrics(rec, run.events, run.history)


def live_stream() -> rr.RecordingStream:
    """A stream shown live in a newly spawned native Rerun viewer (for `run --live`)."""
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.set_log_time_enabled(False)
    rec.spawn(default_blueprint=blueprint())
    return rec


def _open_stream(history: TrialHistory, out: Path) -> rr.RecordingStream:
    """A stream saved to `out`, its id derived from the trials' content hash (reproducible)."""
    digest = history.info.content_hash.split(":")[-1]
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.UUID(hex=digest[:32]))
    rec.set_log_time_enabled(False)  # no wall-clock timeline: the data's own timelines only
    rec.save(out, default_blueprint=blueprint())
    return rec


def blueprint() -> rrb.Blueprint:
    """Cameras left, the SN feature space in the middle, the scalar plots right."""
    grow = rrb.VisibleTimeRange(
        "trial",
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    cameras = rrb.Vertical(
        rrb.Spatial2DView(name="Camera 1: SSD candidates, tried grasp", origin="camera1"),
        rrb.Spatial2DView(name="Camera 2: the lifted object", origin="camera2"),
    )
    features = rrb.Vertical(
        rrb.Spatial2DView(
            name="SN feature space (Fig. 6)",
            origin="feature_space",
            time_ranges=grow,
            # The SN's outputs lie in [-1, 1]^2; the margin keeps edge points and the centre's
            # label inside the view.
            visual_bounds=rrb.VisualBounds2D(x_range=[-1.2, 1.2], y_range=[-1.2, 1.2]),
        ),
        rrb.TextDocumentView(name="Dataset version of the trial", origin="trial/version"),
        row_shares=[4, 1],
    )
    # The three plots share one x range (the trial timeline), whatever each one's data spans.
    shared = rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)
    plots = rrb.Vertical(
        rrb.TimeSeriesView(name="S and y per trial", origin="scores", axis_x=shared),
        rrb.TimeSeriesView(
            name="Success rates (1), (2); share of SSD-proposed trials",
            origin="metrics",
            axis_x=shared,
        ),
        rrb.TimeSeriesView(name="Training losses", origin="train", axis_x=shared),
    )
    return rrb.Blueprint(
        rrb.Horizontal(cameras, features, plots, column_shares=[2, 2, 2]),
        rrb.TimePanel(timeline="trial"),
    )


def _png(image: np.ndarray) -> rr.EncodedImage:
    """An RGB uint8 image as a lossless PNG for Rerun (raw frames would bloat the file)."""
    ok, data = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("PNG encoding failed")
    return rr.EncodedImage(contents=data.tobytes(), media_type="image/png")


def _log_presamples(rec: rr.RecordingStream, sn: Any, presamples: list) -> None:
    """Pre-samples (optimum / sub-optimum) and the optimum's centre, static in feature space."""
    if not presamples:
        return
    points = embed(sn, np.stack([p.image_side for p in presamples]))
    if points is None:
        return
    optimal = np.array([p.optimal for p in presamples])
    rec.log(
        "feature_space/presamples",
        rr.Points2D(
            points,
            colors=[OPTIMUM if o else SUBOPTIMUM for o in optimal],
            radii=PRESAMPLE_RADIUS,  # no labels: 30 of them would cover the cloud
        ),
        static=True,
    )
    if optimal.any():
        # One centre per designed optimum (kind and size), as Eq. 6 measures S against them.
        groups = np.array([p.group for p in presamples])[optimal]
        centres = optimum_centres(points[optimal], groups)
        names = np.unique(groups)
        labels = ["optimum"] if len(names) == 1 else [f"optimum, group {g}" for g in names]
        rec.log(
            "feature_space/optimum_centre",
            rr.Points2D(centres, colors=[0, 0, 0], radii=CENTRE_RADIUS, labels=labels),
            static=True,
        )


def _log_trials(rec: rr.RecordingStream, store: RunStore, history: TrialHistory, sn: Any) -> None:
    """Per trial: both cameras, the tried grasp (and SSD candidates), S, y, version, point."""
    table, path = history.table, history.info.path
    successful = np.flatnonzero(table[SUCCESS_COLUMN].astype(bool))
    points = embed_trials(sn, path, successful)
    point_of = {} if points is None else dict(zip(successful.tolist(), points, strict=True))
    predictor, shown = CandidatePredictor(store), False
    for rows in batches(np.arange(history.n)):
        images = zip(read_top_images(path, rows), read_side_images(path, rows), strict=True)
        for row, (top, side) in zip(rows.tolist(), images, strict=True):
            version = history.versions[int(history.first_version[row])]
            _set_trial_time(rec, table, row)
            rec.log("camera1/image", _png(top))
            rec.log("camera2/image", _png(side))
            rec.log("camera1/grasp", _grasp_strip(table, row))
            shown = _log_candidates(rec, predictor(version, top), shown)
            _log_scores(rec, table, row, point_of.get(row))
            rec.log("trial/version", rr.TextDocument(describe(version)))


def _set_trial_time(rec: rr.RecordingStream, table: dict, row: int) -> None:
    rec.reset_time()  # drop the iteration timelines a metrics event may have set
    rec.set_time("trial", sequence=int(table["index"][row]))
    rec.set_time("scene", sequence=int(table[EPISODE_INDEX][row]))


def _grasp_strip(table: dict, row: int) -> rr.LineStrips2D:
    success = bool(table[SUCCESS_COLUMN][row])
    label = f"{'success' if success else 'failure'}, S={float(table['grasp.score'][row]):.2f}"
    return rr.LineStrips2D(
        [box_outline(table[BOX][row])],
        colors=[SUCCESS if success else FAILURE],
        radii=rr.Radius.ui_points(2.0),
        labels=[label],
    )


def _log_candidates(rec: rr.RecordingStream, found: Candidates | None, shown: bool) -> bool:
    """Log a trial's candidates (or clear the previous trial's); whether any are shown now."""
    if found is None:
        if shown:
            rec.log("camera1/candidates", rr.Clear(recursive=False))
        return False
    rec.log(
        "camera1/candidates",
        rr.LineStrips2D(
            [box_outline(box) for box in found.boxes],
            colors=[CANDIDATE] * len(found.boxes),
            labels=[f"{k + 1}: s={s:.2f}" for k, s in enumerate(found.s)],
        ),
    )
    return True


def _log_scores(rec: rr.RecordingStream, table: dict, row: int, point: Any) -> None:
    score = float(table[SCORE][row])
    rec.log("scores/S", rr.Scalars(score))
    rec.log("scores/y", rr.Scalars(float(table[LABEL][row])))
    if point is not None:
        rec.log(
            "feature_space/trials",
            rr.Points2D(
                [point],
                colors=score_colors(np.array([score])),
                radii=TRIAL_RADIUS,  # the trial and its S are the time cursor's, not a label
            ),
        )


def _log_metrics(rec: rr.RecordingStream, events: list[dict], history: TrialHistory) -> None:
    """Evaluation rates and training losses; events of other kinds are skipped."""
    for event in events:
        if event.get("event") == EVAL_EVENT:
            _log_eval(rec, event, history)
        elif event.get("event") == TRAIN_EVENT and isinstance(event.get("loss"), int | float):
            _log_train(rec, event)
        elif event.get("event") == COLLECT_EVENT and isinstance(
            event.get("ssd_share"), int | float
        ):
            _log_collect(rec, event, history)


def _set_scene_time(rec: rr.RecordingStream, scene: int, history: TrialHistory) -> None:
    """The scene timeline, and the trial timeline just after that scene's last trial."""
    rec.set_time("scene", sequence=scene)
    last = history.table["index"][history.table[EPISODE_INDEX] <= scene]
    if len(last):
        rec.set_time("trial", sequence=int(last.max()))


def _log_collect(rec: rr.RecordingStream, event: dict, history: TrialHistory) -> None:
    """Share of a scene's trials that were SSD candidates (Algorithm 1 exploiting)."""
    rec.reset_time()
    if isinstance(event.get("scene"), int):
        _set_scene_time(rec, event["scene"], history)
    rec.log("metrics/ssd_share", rr.Scalars(float(event["ssd_share"])))


def _log_eval(rec: rr.RecordingStream, event: dict, history: TrialHistory) -> None:
    rec.reset_time()
    if isinstance(event.get("ssd_iterations"), int):
        rec.set_time("ssd_iteration", sequence=event["ssd_iterations"])
    if isinstance(event.get("scene"), int):
        _set_scene_time(rec, event["scene"], history)
    method = str(event.get("method", "proposed"))
    # A standalone `evaluate`'s rates are plotted apart from the run's own evaluations.
    metrics = "metrics/standalone" if standalone(event) else "metrics"
    for condition in ("cond1", "cond2", "held_cond1"):  # held_cond1: condition (1) as held
        if isinstance(event.get(condition), int | float):
            rec.log(f"{metrics}/{condition}/{method}", rr.Scalars(float(event[condition])))


def _log_train(rec: rr.RecordingStream, event: dict) -> None:
    model = str(event.get("model", "model"))
    rec.reset_time()
    if isinstance(event.get("iteration"), int):
        rec.set_time(f"{model}_iteration", sequence=event["iteration"])
    rec.log(f"train/loss/{model}", rr.Scalars(float(event["loss"])))
    for name, value in (event.get("parts") or {}).items():
        if isinstance(value, int | float):
            rec.log(f"train/parts/{model}/{name}", rr.Scalars(float(value)))


def _open_viewer(out: Path, serve: bool) -> None:
    """Open `out` in the native viewer (detached) or serve it to a browser (blocks)."""
    command = [sys.executable, "-m", "rerun", *(["--serve-web"] if serve else []), str(out)]
    process = subprocess.Popen(command)  # our own interpreter and file
    if serve:
        process.wait()
