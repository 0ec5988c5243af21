"""The paper's figures as RGB images: Fig. 4 (success rates), Fig. 5 (SSD predictions), Fig. 6
(the SN feature space). Each `figureN` takes plain data and returns an (H, W, 3) uint8 canvas;
report.py gathers the data from a run directory.
"""

from collections import defaultdict
from dataclasses import dataclass

import cv2
import numpy as np

from siamgrasp.datasets.metrics import EVAL_EVENT, events_of
from siamgrasp.robot.conditions import STRICT_POSITION_CM
from siamgrasp.viz import plot
from siamgrasp.viz.candidates import Candidates
from siamgrasp.viz.colors import (
    BLACK,
    CANDIDATE,
    FAILURE,
    LEFT,
    NEAR,
    OPTIMUM,
    RIGHT,
    SERIES,
    SUBOPTIMUM,
    SUCCESS,
    UNKNOWN,
)
from siamgrasp.viz.geometry import box_outline

PANEL = 300  # side of a camera-1 panel in Fig. 5 (px)
THUMB = 140  # side of a camera-2 thumbnail in Fig. 6 (px)


def no_data(title: str, reason: str, size: tuple[int, int] = (240, 900)) -> np.ndarray:
    """A figure that says why it is empty (the report links it either way)."""
    image = plot.canvas(*size)
    plot.text(image, title, (size[1] // 2, 60), plot.TITLE_SCALE, anchor="center")
    plot.text(image, reason, (size[1] // 2, 130), plot.LABEL_SCALE, anchor="center")
    return image


# ---- Fig. 4 ------------------------------------------------------------------------------


def success_curves(events: list[dict]) -> tuple[dict[tuple[str, str], np.ndarray], str]:
    """{(method, condition): (K, 2) [x, rate %]} averaged over repeats, and the x quantity.

    x is `ssd_iterations` when every eval event has it, else `scene`.
    """
    evals = events_of(events, EVAL_EVENT)
    key = "ssd_iterations" if all("ssd_iterations" in e for e in evals) else "scene"
    grouped: dict[tuple[str, str], dict[float, list[float]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for event in evals:
        for condition in ("cond1", "cond2"):
            if isinstance(event.get(condition), int | float) and key in event:
                method = str(event.get("method", "proposed"))
                grouped[(method, condition)][float(event[key])].append(100.0 * event[condition])
    curves = {
        name: np.array([[x, float(np.mean(v))] for x, v in sorted(points.items())])
        for name, points in sorted(grouped.items())
    }
    return curves, key


def figure4(events: list[dict]) -> np.ndarray:
    """Success rate (%) against SSD training iterations, per method and condition."""
    curves, key = success_curves(events)
    title = "Fig. 4: success rate during training"
    if not curves:
        return no_data(title, "no evaluation events in metrics.jsonl")
    image = plot.canvas(620, 960)
    xs = np.concatenate([c[:, 0] for c in curves.values()])
    # Training starts at iteration 0, so the axis does too (as in the paper's Fig. 4).
    xlim = (0.0, 1.05 * xs.max()) if xs.min() >= 0 and xs.max() > 0 else plot.padded_limits(xs)
    axes = plot.Axes(image, (110, 60, 930, 520), xlim, (0.0, 100.0))
    xlabel = "SSD training iterations" if key == "ssd_iterations" else "scenes collected"
    axes.frame(title, xlabel, "success rate (%)")
    methods = sorted({m for m, _ in curves})
    for (method, condition), points in curves.items():
        color = SERIES[methods.index(method) % len(SERIES)]
        cond = "cond. 1 (optimum)" if condition == "cond1" else "cond. 2 (any grasp)"
        line, mark = ("solid", "circle") if condition == "cond1" else ("dashed", "square")
        axes.plot(points[:, 0], points[:, 1], plot.Series(f"{method}, {cond}", color, mark, line))
    # Condition (2) curves run high and condition (1) curves low: the middle is freest.
    axes.legend("center right")
    return image


# ---- Fig. 5 ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig5Panel:
    """One trial of Fig. 5: its camera-1 image, its grasp and the SSD's candidates."""

    image: np.ndarray  # camera 1, (H, W, 3) uint8
    box: np.ndarray  # (5,) the trial's grasp (the ground truth when it succeeded)
    success: bool
    candidates: Candidates | None
    caption: tuple[str, str]  # two lines under the panel


def _draw_box(image: np.ndarray, box: np.ndarray, scale: float, color, thickness: int) -> None:
    corners = np.round(box_outline(box)[:4] * scale + (scale - 1) / 2).astype(np.int32)
    cv2.polylines(image, [corners], True, color, thickness, cv2.LINE_AA)


def _panel(panel: Fig5Panel) -> np.ndarray:
    """The camera-1 image at PANEL px with numbered candidates and the trial's box."""
    scale = PANEL / panel.image.shape[1]
    image = cv2.resize(panel.image, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)
    found = panel.candidates
    for k, box in enumerate([] if found is None else found.boxes):
        _draw_box(image, box, scale, CANDIDATE, 1)
        u, v = box[0] * scale, box[1] * scale
        origin = (round(u) + 4, round(v) - 4)
        plot.text(image, str(k + 1), origin, 0.55, BLACK, thickness=4)  # dark halo
        plot.text(image, str(k + 1), origin, 0.55, CANDIDATE, thickness=2)
    _draw_box(image, panel.box, scale, SUCCESS if panel.success else FAILURE, 2)
    return image


def figure5(panels: list[Fig5Panel]) -> np.ndarray:
    """Camera-1 panels side by side, each with two caption lines, and a legend line."""
    title = "Fig. 5: SSD predictions during training"
    if not panels:
        return no_data(title, "no trials")
    gap, top = 40, 60
    width = len(panels) * (PANEL + gap) + gap
    image = plot.canvas(top + PANEL + 130, max(width, 760))
    plot.text(image, title, (image.shape[1] // 2, 36), plot.TITLE_SCALE, anchor="center")
    for k, panel in enumerate(panels):
        u = gap + k * (PANEL + gap)
        image[top : top + PANEL, u : u + PANEL] = _panel(panel)
        for line, caption in enumerate(panel.caption):
            plot.text(image, caption, (u, top + PANEL + 24 + 20 * line))
    legend = (
        "yellow: SSD candidates, numbered by conf (1 = highest)",
        "green: the trial's grasp (its ground truth); red: a failed grasp",
    )
    for line, words in enumerate(legend):
        plot.text(image, words, (gap, image.shape[0] - 36 + 20 * line), 0.5)
    return image


# ---- Fig. 6 ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig6Data:
    """SN points of successful trials and of the pre-samples, with their ground truth."""

    points: np.ndarray  # (N, 2) trials' SN features
    offset_cm: np.ndarray  # (N,) signed offset along the object; NaN without sim truth
    thumbnails: dict[int, np.ndarray]  # group -> camera-2 image of its representative
    trial_index: np.ndarray  # (N,) global frame index
    presample_points: np.ndarray  # (M, 2)
    presample_optimal: np.ndarray  # (M,) bool
    sn_ref: str  # e.g. "sn@v3"

    @staticmethod
    def empty(sn_ref: str) -> "Fig6Data":
        """No point to draw (no successful trial, or no SN)."""
        none2, none = np.zeros((0, 2)), np.zeros(0)
        return Fig6Data(none2, none, {}, none.astype(int), none2, none.astype(bool), sn_ref)


GROUPS = (  # name, colour, marker; "left" / "right" are the sides of d (see geometry.py)
    ("near optimum (|d| <= 1 cm)", NEAR, "circle"),
    ("left of optimum (d < -1 cm)", LEFT, "triangle"),
    ("right of optimum (d > +1 cm)", RIGHT, "square"),
    ("without simulator truth", UNKNOWN, "circle"),
)


def offset_groups(offset_cm: np.ndarray) -> np.ndarray:
    """(N,) group index into GROUPS: 0 near, 1 left, 2 right, 3 unknown (NaN offset)."""
    d = np.asarray(offset_cm, dtype=np.float64)
    groups = np.where(d < -STRICT_POSITION_CM, 1, np.where(d > STRICT_POSITION_CM, 2, 0))
    return np.where(np.isnan(d), 3, groups)


def figure6(data: Fig6Data) -> np.ndarray:
    """Scatter of the feature space (trials by group, pre-samples) above camera-2 thumbnails."""
    title = f"Fig. 6: SN feature space ({data.sn_ref})"
    if len(data.points) == 0:
        return no_data(title, "no successful trial, or no SN checkpoint")
    image = plot.canvas(900, 1160)
    everything = np.concatenate([data.points, data.presample_points.reshape(-1, 2)])
    xlim, ylim = (plot.padded_limits(everything[:, k], 0.08) for k in (0, 1))
    axes = plot.Axes(image, (130, 60, 770, 560), xlim, ylim)
    axes.frame(title, "SN feature f1 (dimensionless)", "SN feature f2 (dimensionless)")
    _scatter_presamples(axes, data)
    _scatter_trials(axes, data)
    _legend_outside(image, axes)
    _thumbnails(image, data, top=665)
    return image


def _scatter_presamples(axes: plot.Axes, data: Fig6Data) -> None:
    """Pre-samples (drawn first, under the trials) and the optimum centre of Eq. 6."""
    optimal = data.presample_optimal.astype(bool)
    for flag, name, color, mark in (
        (True, "optimum pre-sample", OPTIMUM, "star"),
        (False, "sub-optimum pre-sample", SUBOPTIMUM, "cross"),
    ):
        chosen = optimal == flag
        if chosen.any():
            pts = data.presample_points[chosen]
            axes.scatter(pts[:, 0], pts[:, 1], plot.Series(name, color, mark), size=14)
    if optimal.any():
        centre = data.presample_points[optimal].mean(axis=0)
        series = plot.Series("optimum centre (Eq. 6)", BLACK, "diamond")
        axes.scatter([centre[0]], [centre[1]], series, size=16)


def _scatter_trials(axes: plot.Axes, data: Fig6Data) -> None:
    groups = offset_groups(data.offset_cm)
    for k, (name, color, mark) in enumerate(GROUPS):
        chosen = groups == k
        if chosen.any():
            series = plot.Series(f"trials {name}", color, mark)
            axes.scatter(data.points[chosen, 0], data.points[chosen, 1], series, size=11)


def _legend_outside(image: np.ndarray, axes: plot.Axes) -> None:
    """Move the legend to the right of the axes (the scatter fills its own corners)."""
    entries = list(dict.fromkeys(axes.legend_entries))
    side = plot.Axes(image, (780, 60, 1150, 90 + 22 * len(entries)), (0, 1), (0, 1), entries)
    side.legend("upper left")


def representatives(points: np.ndarray, offset_cm: np.ndarray) -> dict[int, int]:
    """{group: row} of the trial nearest its group's mean point, for each non-empty group."""
    groups = offset_groups(offset_cm)
    chosen = {}
    for k in range(len(GROUPS)):
        members = np.flatnonzero(groups == k)
        if len(members):
            distance = np.linalg.norm(points[members] - points[members].mean(axis=0), axis=1)
            chosen[k] = int(members[np.argmin(distance)])
    return chosen


def _thumbnails(image: np.ndarray, data: Fig6Data, top: int) -> None:
    """The camera-2 image of each group's representative, framed in the group's colour."""
    u = 130
    plot.text(image, "camera 2, one trial per group (nearest its group's mean):", (u, top - 14))
    for k, thumb in sorted(data.thumbnails.items()):
        name, color, _ = GROUPS[k]
        row = representatives(data.points, data.offset_cm)[k]
        thumb = cv2.resize(thumb, (THUMB, THUMB), interpolation=cv2.INTER_AREA)
        image[top : top + THUMB, u : u + THUMB] = thumb
        cv2.rectangle(image, (u - 3, top - 3), (u + THUMB + 2, top + THUMB + 2), color, 3)
        d = data.offset_cm[row]
        detail = f"trial {int(data.trial_index[row])}, " + (
            "d unknown" if np.isnan(d) else f"d={d:+.1f} cm"
        )
        plot.text(image, name.split(" (")[0], (u, top + THUMB + 22), 0.45)
        plot.text(image, detail, (u, top + THUMB + 40), 0.45)
        u += THUMB + 60
