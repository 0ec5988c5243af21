"""Small plots drawn with OpenCV: axes with ticks, labels, title, lines, markers and a legend.

matplotlib is not a dependency of siamgrasp; these few primitives draw the report's figures
with cv2 (already required). Coordinates: data (x, y) with y up; canvas pixels (u, v) with v
down. Colours are RGB tuples; canvases are (H, W, 3) uint8 RGB. Text is ASCII (Hershey).
"""

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from siamgrasp.errors import SiamgraspError
from siamgrasp.viz.colors import BLACK, GRAY, LIGHT, WHITE

FONT = cv2.FONT_HERSHEY_SIMPLEX
TEXT_SCALE = 0.5  # tick labels and legend
LABEL_SCALE = 0.6  # axis labels
TITLE_SCALE = 0.7
MARKERS = {
    "circle": None,
    "square": cv2.MARKER_SQUARE,
    "diamond": cv2.MARKER_DIAMOND,
    "triangle": cv2.MARKER_TRIANGLE_UP,
    "star": cv2.MARKER_STAR,
    "cross": cv2.MARKER_TILTED_CROSS,
}

Color = tuple[int, int, int]


def canvas(height: int, width: int) -> np.ndarray:
    return np.full((height, width, 3), 255, np.uint8)


def text(
    image: np.ndarray,
    value: str,
    origin: tuple[int, int],
    scale: float = TEXT_SCALE,
    color: Color = BLACK,
    anchor: str = "left",
    thickness: int = 1,
) -> None:
    """Draw `value` with its baseline at origin v; anchor 'left', 'center' or 'right' in u."""
    (w, _), _ = cv2.getTextSize(value, FONT, scale, thickness)
    shift = {"left": 0, "center": w // 2, "right": w}[anchor]
    u, v = origin
    cv2.putText(image, value, (u - shift, v), FONT, scale, color, thickness, cv2.LINE_AA)


def vertical_text(image: np.ndarray, value: str, centre: tuple[int, int], scale: float) -> None:
    """Text rotated 90 degrees counter-clockwise (reads bottom to top), centred at `centre`."""
    (w, h), base = cv2.getTextSize(value, FONT, scale, 1)
    strip = np.full((h + base + 4, w + 4, 3), 255, np.uint8)
    cv2.putText(strip, value, (2, h + 2), FONT, scale, BLACK, 1, cv2.LINE_AA)
    rotated = np.rot90(strip)  # (w + 4, h + base + 4, 3)
    u0, v0 = centre[0] - rotated.shape[1] // 2, centre[1] - rotated.shape[0] // 2
    region = image[v0 : v0 + rotated.shape[0], u0 : u0 + rotated.shape[1]]
    np.minimum(region, rotated[: region.shape[0], : region.shape[1]], out=region)


def nice_ticks(low: float, high: float, target: int = 6) -> np.ndarray:
    """Tick values at 1, 2 or 5 x 10^k steps covering [low, high], about `target` of them."""
    span = max(high - low, 1e-12)
    raw = span / target
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1, 2, 5, 10) if m * power >= raw)
    first = math.ceil(low / step - 1e-9) * step
    return np.arange(first, high + step * 1e-6, step)


def tick_label(value: float, step: float) -> str:
    decimals = max(0, -math.floor(math.log10(step))) if step < 1 else 0
    return f"{value:.{decimals}f}"


def dashed_line(image, p0, p1, color: Color, thickness: int = 2, dash: int = 9) -> None:
    length = math.hypot(p1[0] - p0[0], p1[1] - p0[1])
    for start in np.arange(0.0, length, 2 * dash):
        a = start / max(length, 1e-9)
        b = min(start + dash, length) / max(length, 1e-9)
        q0 = (round(p0[0] + a * (p1[0] - p0[0])), round(p0[1] + a * (p1[1] - p0[1])))
        q1 = (round(p0[0] + b * (p1[0] - p0[0])), round(p0[1] + b * (p1[1] - p0[1])))
        cv2.line(image, q0, q1, color, thickness, cv2.LINE_AA)


def marker(image, point, color: Color, kind: str = "circle", size: int = 9) -> None:
    """A marker centred at pixel `point`; circles and squares get a thin dark edge."""
    u, v = round(point[0]), round(point[1])
    if kind == "circle":
        cv2.circle(image, (u, v), size // 2, color, -1, cv2.LINE_AA)
        cv2.circle(image, (u, v), size // 2, GRAY, 1, cv2.LINE_AA)
        return
    cv2.drawMarker(image, (u, v), color, MARKERS[kind], size, 2, cv2.LINE_AA)


@dataclass(frozen=True)
class Series:
    """One legend entry: how a line or a set of markers looks."""

    label: str
    color: Color
    marker: str = "circle"
    line: str | None = None  # None (markers only), "solid" or "dashed"


@dataclass
class Axes:
    """A data rectangle on a canvas: `rect` = (u0, v0, u1, v1) pixels, limits in data units."""

    image: np.ndarray
    rect: tuple[int, int, int, int]
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    legend_entries: list[Series] = field(default_factory=list)

    def to_px(self, x: float, y: float) -> tuple[float, float]:
        u0, v0, u1, v1 = self.rect
        fx = (x - self.xlim[0]) / (self.xlim[1] - self.xlim[0])
        fy = (y - self.ylim[0]) / (self.ylim[1] - self.ylim[0])
        return u0 + fx * (u1 - u0), v1 - fy * (v1 - v0)

    def frame(self, title: str, xlabel: str, ylabel: str) -> None:
        """Grid, ticks and tick labels, the box, axis labels and the title."""
        u0, v0, u1, v1 = self.rect
        xticks, yticks = nice_ticks(*self.xlim), nice_ticks(*self.ylim)
        for x in xticks:
            u = round(self.to_px(x, 0)[0])
            cv2.line(self.image, (u, v0), (u, v1), LIGHT, 1)
            text(self.image, tick_label(x, _step(xticks)), (u, v1 + 20), anchor="center")
        labels = [tick_label(y, _step(yticks)) for y in yticks]
        for y, label in zip(yticks, labels, strict=True):
            v = round(self.to_px(0, y)[1])
            cv2.line(self.image, (u0, v), (u1, v), LIGHT, 1)
            text(self.image, label, (u0 - 8, v + 5), anchor="right")
        cv2.rectangle(self.image, (u0, v0), (u1, v1), BLACK, 1)
        text(self.image, xlabel, ((u0 + u1) // 2, v1 + 48), LABEL_SCALE, anchor="center")
        widest = max(cv2.getTextSize(label, FONT, TEXT_SCALE, 1)[0][0] for label in labels)
        vertical_text(self.image, ylabel, (u0 - widest - 26, (v0 + v1) // 2), LABEL_SCALE)
        text(self.image, title, ((u0 + u1) // 2, v0 - 16), TITLE_SCALE, anchor="center")

    def plot(self, xs: Sequence[float], ys: Sequence[float], series: Series) -> None:
        """A line through the points (solid or dashed) with a marker at each."""
        points = [self.to_px(x, y) for x, y in zip(xs, ys, strict=True)]
        for p0, p1 in itertools.pairwise(points):
            if series.line == "dashed":
                dashed_line(self.image, p0, p1, series.color)
            elif series.line == "solid":
                q0, q1 = (round(p0[0]), round(p0[1])), (round(p1[0]), round(p1[1]))
                cv2.line(self.image, q0, q1, series.color, 2, cv2.LINE_AA)
        for point in points:
            marker(self.image, point, series.color, series.marker)
        self.legend_entries.append(series)

    def scatter(self, xs, ys, series: Series, size: int = 9) -> None:
        for x, y in zip(xs, ys, strict=True):
            marker(self.image, self.to_px(x, y), series.color, series.marker, size)
        self.legend_entries.append(series)

    def legend(self, corner: str = "lower right") -> None:
        """A boxed legend of every series drawn, inside the given corner of the axes."""
        entries = list(dict.fromkeys(self.legend_entries))
        if not entries:
            return
        width = 50 + max(cv2.getTextSize(e.label, FONT, TEXT_SCALE, 1)[0][0] for e in entries)
        height = 10 + 22 * len(entries)
        u0, v0, u1, v1 = self.rect
        left = u1 - width - 10 if "right" in corner else u0 + 10
        if "center" in corner:
            top = (v0 + v1 - height) // 2
        else:
            top = v1 - height - 10 if "lower" in corner else v0 + 10
        cv2.rectangle(self.image, (left, top), (left + width, top + height), WHITE, -1)
        cv2.rectangle(self.image, (left, top), (left + width, top + height), GRAY, 1)
        for k, entry in enumerate(entries):
            v = top + 18 + 22 * k
            self._legend_sample(entry, left + 8, v - 5)
            text(self.image, entry.label, (left + 44, v))

    def _legend_sample(self, entry: Series, u: int, v: int) -> None:
        if entry.line == "dashed":
            dashed_line(self.image, (u, v), (u + 28, v), entry.color, dash=6)
        elif entry.line == "solid":
            cv2.line(self.image, (u, v), (u + 28, v), entry.color, 2, cv2.LINE_AA)
        marker(self.image, (u + 14, v), entry.color, entry.marker)


def _step(ticks: np.ndarray) -> float:
    return float(ticks[1] - ticks[0]) if len(ticks) > 1 else 1.0


def padded_limits(values: np.ndarray, pad: float = 0.05, floor: float = 1.0):
    """(low, high) around `values` with `pad` of the span on each side (never empty).

    A single value (or equal values) gets a span of 10% of its size, at least `floor`.
    """
    values = np.asarray(values, dtype=np.float64)
    low, high = float(values.min()), float(values.max())
    if high <= low:
        half = max(0.1 * abs(high), floor) / 2
        return low - half, high + half
    return low - pad * (high - low), high + pad * (high - low)


def save_png(image: np.ndarray, path) -> None:
    """Write an RGB canvas as PNG."""
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise SiamgraspError(f"could not write {path}")
