"""The paper's figures with matplotlib: Fig. 4 (success rates, both methods and conditions,
bands over seeds), Fig. 5 (SSD predictions on camera 1), Fig. 6 (the SN feature space). Each
`figureN` takes plain data and returns a `matplotlib.figure.Figure` (no pyplot state);
`save_figure` writes it as PNG and PDF. report.py gathers the data from a run directory.
"""

from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from siamgrasp.datasets.metrics import EVAL_EVENT, events_of
from siamgrasp.robot.conditions import STRICT_ANGLE_DEG, STRICT_POSITION_CM
from siamgrasp.statistics import CONFIDENCE, t_interval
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

DPI = 100  # pixels per inch of the PNGs
METHOD_ORDER = ("baseline", "proposed")  # the paper's Fig. 4: baseline blue, proposed red
CONDITIONS = {
    "cond1": (f"cond. (1): within {STRICT_ANGLE_DEG:g} deg and {STRICT_POSITION_CM:g} cm", "-"),
    "cond2": ("cond. (2): any successful grasp", "--"),
}


def rgb(color: tuple[int, int, int]) -> tuple[float, float, float]:
    """A colour of `colors` (0-255) as matplotlib's (0-1)."""
    return tuple(c / 255.0 for c in color)


def save_figure(figure: Figure, png: Path) -> None:
    """The figure as `png` and, beside it, the same as a vector PDF."""
    png = Path(png)
    figure.savefig(png, dpi=DPI)
    figure.savefig(png.with_suffix(".pdf"))


def no_data(title: str, reason: str) -> Figure:
    """A figure that says why it is empty (the report links it either way)."""
    figure = Figure(figsize=(9.0, 2.4), dpi=DPI)
    figure.text(0.5, 0.65, title, ha="center", fontsize=14)
    figure.text(0.5, 0.35, reason, ha="center", fontsize=11)
    return figure


def method_color(method: str, methods: list[str]) -> tuple[float, float, float]:
    """A method's colour whatever else is drawn: baseline blue, proposed red (the paper's)."""
    order = list(METHOD_ORDER) + sorted(m for m in methods if m not in METHOD_ORDER)
    return rgb(SERIES[order.index(method) % len(SERIES)])


# ---- Fig. 4 ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Curve:
    """One method's rate (%) under one condition at each x: mean over seeds and its band."""

    x: np.ndarray
    mean: np.ndarray
    low: np.ndarray  # the t interval's bounds over seeds (the mean itself with one seed)
    high: np.ndarray
    n: np.ndarray  # seeds at each x


def object_label(event: dict, default: str = "") -> str:
    """An eval event's (or a world config's) object, non-centre optimum and sizes other than
    the objects' own, else `default` (the run's own): underscores as spaces, and a mixed
    scene's kinds (`world.object` is their comma list) joined by "and", as Table II names
    them: "ladle and rice paddle", "cylinder (sizes 0.7,1,1.3)"."""
    if "object" not in event:
        return default
    optimum, sizes = event.get("optimum"), event.get("sizes")
    name = " and ".join(kind.replace("_", " ") for kind in str(event["object"]).split(","))
    name += f" ({optimum} optimum)" if optimum not in (None, "center") else ""
    return name + (f" (sizes {sizes})" if _resizes(sizes) else "")


def _resizes(sizes: object) -> bool:
    """Whether a `world.sizes` text scales any object (a lone factor 1 leaves all as built)."""
    return sizes is not None and [float(s) for s in str(sizes).split(",")] != [1.0]


def success_curves(
    events: list[dict], default_object: str = ""
) -> tuple[dict[tuple[str, str, str], Curve], str]:
    """{(object, method, condition): Curve} over the eval events' seeds, and the x quantity.

    x is `ssd_iterations` when every eval event has it, else `scene`. Objects (and designs)
    are kept apart: seeds of one object and design are what a band averages.
    """
    evals = events_of(events, EVAL_EVENT)
    key = "ssd_iterations" if all("ssd_iterations" in e for e in evals) else "scene"
    grouped: dict[tuple[str, str, str], dict[float, list[float]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for event in evals:
        for condition in CONDITIONS:
            if isinstance(event.get(condition), int | float) and key in event:
                method = str(event.get("method", "proposed"))
                name = (object_label(event, default_object), method, condition)
                grouped[name][float(event[key])].append(100.0 * event[condition])
    curves = {}
    for name, points in sorted(grouped.items()):
        xs = sorted(points)
        stats = [t_interval(points[x]) for x in xs]
        curves[name] = Curve(
            x=np.array(xs),
            mean=np.array([s["mean"] for s in stats]),
            low=np.clip([s["low"] for s in stats], 0.0, 100.0),
            high=np.clip([s["high"] for s in stats], 0.0, 100.0),
            n=np.array([s["n"] for s in stats]),
        )
    return curves, key


def figure4(events: list[dict], default_object: str = "") -> Figure:
    """Success rate (%) against SSD training iterations, one panel per object and design:
    each method in its colour, condition (1) solid and (2) dashed, the mean over seeds with
    its t interval as a band."""
    curves, key = success_curves(events, default_object)
    title = "Fig. 4: success rate during training"
    if not curves:
        return no_data(title, "no evaluation events in metrics.jsonl")
    objects = sorted({o for o, _, _ in curves})
    figure = Figure(figsize=(max(9.6, 6.0 * len(objects)), 6.2), dpi=DPI, layout="constrained")
    panels = figure.subplots(1, len(objects), sharey=True, squeeze=False)[0]
    methods = sorted({m for _, m, _ in curves})
    xs = np.concatenate([c.x for c in curves.values()])
    for axes, obj in zip(panels, objects, strict=True):
        for (name, method, condition), curve in curves.items():
            if name == obj:
                _plot_curve(axes, curve, method_color(method, methods), method, condition)
        axes.set_xlim(0.0 if xs.min() >= 0 else xs.min(), 1.03 * max(xs.max(), 1.0))
        axes.set_ylim(0.0, 100.0)
        axes.set_xlabel("SSD training iterations" if key == "ssd_iterations" else "scenes")
        axes.set_title(obj or "the run's object", fontsize=11)
        axes.grid(alpha=0.3)
        axes.legend(loc="center right", fontsize=8)
    panels[0].set_ylabel("success rate (%)")
    if any(c.n.max() > 1 for c in curves.values()):
        title += f"; bands: {CONFIDENCE:.0%} t interval of the mean over seeds"
    figure.suptitle(title)
    return figure


def _plot_curve(axes, curve: Curve, color, method: str, condition: str) -> None:
    label, style = CONDITIONS[condition]
    seeds = int(curve.n.max())
    name = f"{method}, {label} (n = {seeds} seed{'s' * (seeds > 1)})"
    axes.plot(curve.x, curve.mean, style, color=color, lw=2.5, marker="o", ms=5, label=name)
    if seeds > 1:
        axes.fill_between(curve.x, curve.low, curve.high, color=color, alpha=0.15, lw=0)


# ---- Fig. 5 ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig5Panel:
    """One trial of Fig. 5: its camera-1 image, its grasp and the SSD's candidates."""

    image: np.ndarray  # camera 1, (H, W, 3) uint8
    box: np.ndarray  # (5,) the trial's grasp (the ground truth when it succeeded)
    success: bool
    candidates: Candidates | None
    caption: tuple[str, str]  # two lines under the panel


def _draw_box(axes, box: np.ndarray, color, width: float) -> None:
    axes.add_patch(Polygon(box_outline(box)[:4], closed=True, fill=False, ec=color, lw=width))


def _panel(axes, panel: Fig5Panel) -> None:
    """The camera-1 image with numbered candidates and the trial's box."""
    axes.imshow(panel.image, interpolation="nearest")
    found = panel.candidates
    for k, box in enumerate([] if found is None else found.boxes):
        _draw_box(axes, box, rgb(CANDIDATE), 1.2)
        halo = {"fc": "black", "alpha": 0.5, "pad": 0.5, "lw": 0}
        number = {"color": rgb(CANDIDATE), "fontsize": 9, "fontweight": "bold", "bbox": halo}
        axes.text(box[0] + 3, box[1] - 3, str(k + 1), **number)
    _draw_box(axes, panel.box, rgb(SUCCESS if panel.success else FAILURE), 2.2)
    axes.set_xticks([])
    axes.set_yticks([])
    axes.set_xlabel("\n".join(panel.caption), fontsize=8)


def figure5(panels: list[Fig5Panel]) -> Figure:
    """Camera-1 panels side by side, each with its two caption lines; the legend names only
    what is drawn."""
    title = "Fig. 5: SSD predictions during training"
    if not panels:
        return no_data(title, "no trials")
    figure = Figure(figsize=(max(3.3 * len(panels), 9.0), 4.6), dpi=DPI, layout="constrained")
    for k, panel in enumerate(panels):
        _panel(figure.add_subplot(1, len(panels), k + 1), panel)
    legend = ["green: the trial's grasp (its ground truth); red: a failed grasp"]
    if any(p.candidates is not None and len(p.candidates.boxes) for p in panels):
        legend.insert(0, "yellow: SSD candidates, numbered by p(grasp) (1 = highest)")
    figure.suptitle(title + "\n" + "; ".join(legend), fontsize=11)
    return figure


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


def figure6(data: Fig6Data) -> Figure:
    """Scatter of the feature space (trials by group, pre-samples, the optimum centre) with
    the legend beside it, above one camera-2 thumbnail per group."""
    title = f"Fig. 6: SN feature space ({data.sn_ref})"
    if len(data.points) == 0:
        return no_data(title, "no successful trial, or no SN checkpoint")
    figure = Figure(figsize=(11.6, 9.0), dpi=DPI, layout="constrained")
    top, bottom = figure.subfigures(2, 1, height_ratios=(2.6, 1.0))
    axes = top.add_subplot()
    _scatter_presamples(axes, data)
    _scatter_trials(axes, data)
    axes.set_xlabel("SN feature f1 (dimensionless)")
    axes.set_ylabel("SN feature f2 (dimensionless)")
    axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, markerscale=1.3)
    _thumbnails(bottom, data)
    return figure


_MARKERS = {"circle": "o", "triangle": "^", "square": "s"}


def _scatter_presamples(axes, data: Fig6Data) -> None:
    """Pre-samples (drawn first, under the trials) and the optimum centre of Eq. 6."""
    optimal = data.presample_optimal.astype(bool)
    for flag, name, color, mark in (
        (True, "optimum pre-sample", OPTIMUM, "*"),
        (False, "sub-optimum pre-sample", SUBOPTIMUM, "x"),
    ):
        chosen = optimal == flag
        if chosen.any():
            pts = data.presample_points[chosen]
            axes.scatter(pts[:, 0], pts[:, 1], s=110, marker=mark, color=rgb(color), label=name)
    if optimal.any():
        centre = data.presample_points[optimal].mean(axis=0)
        axes.scatter(*centre, s=140, marker="D", color=rgb(BLACK), label="optimum centre (Eq. 6)")


def _scatter_trials(axes, data: Fig6Data) -> None:
    groups = offset_groups(data.offset_cm)
    for k, (name, color, mark) in enumerate(GROUPS):
        chosen = groups == k
        if chosen.any():
            style = {"s": 45, "alpha": 0.8, "marker": _MARKERS[mark], "color": rgb(color)}
            axes.scatter(*data.points[chosen].T, label=f"trials {name}", **style)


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


def _thumbnails(subfigure, data: Fig6Data) -> None:
    """The camera-2 image of each group's representative, framed in the group's colour."""
    subfigure.suptitle("camera 2, one trial per group (nearest its group's mean)", fontsize=10)
    chosen = representatives(data.points, data.offset_cm)
    items = sorted(data.thumbnails.items())
    for k, (group, thumb) in enumerate(items):
        name, color, _ = GROUPS[group]
        axes = subfigure.add_subplot(1, max(len(items), 4), k + 1)
        axes.imshow(thumb)
        axes.set_xticks([])
        axes.set_yticks([])
        for spine in axes.spines.values():
            spine.set(color=rgb(color), lw=3)
        row = chosen[group]
        d = data.offset_cm[row]
        detail = f"trial {int(data.trial_index[row])}, " + (
            "d unknown" if np.isnan(d) else f"d = {d:+.1f} cm"
        )
        axes.set_xlabel(f"{name.split(' (')[0]}\n{detail}", fontsize=8)
