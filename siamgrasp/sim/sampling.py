"""Random, non-overlapping object placements on the table.

Every object is a union of rectangles (its kind's footprint) plus the clearance its fingers
need at its optimum grasp; an object's footprint may not come within `spacing` of another
object's footprint or clearance, and everything stays inside camera 1's view. The objects of
a mixed scene each keep their own kind's outline, and each object its own size's.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from siamgrasp.errors import ConfigError
from siamgrasp.sim.config import WorldConfig
from siamgrasp.sim.objects import ObjectKind, Rect

_TRIES_PER_OBJECT = 200
_TRIES_PER_SCENE = 50


@dataclass(frozen=True)
class Placement:
    x: float  # m
    y: float  # m
    yaw: float  # rad, object x axis from table +x


def _local_corners(rects: tuple[Rect, ...], grow: float) -> np.ndarray:
    """Corners (R, 4, 2) of each rectangle grown by `grow`, in the object frame."""
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    return np.stack([signs * (r.hx + grow, r.hy + grow) + np.array([r.cx, r.cy]) for r in rects])


def _to_table(local: np.ndarray, place: Placement) -> np.ndarray:
    c, s = math.cos(place.yaw), math.sin(place.yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.array([place.x, place.y])


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex quadrilaterals (4, 2)."""
    for poly in (a, b):
        for i in range(2):
            edge = poly[i + 1] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


@dataclass(frozen=True)
class _Shape:
    """An object kind's outline for placement tests, precomputed once per scene draw."""

    exact: np.ndarray  # (R + 1, 4, 2) footprint and finger clearance, for the view test
    body: np.ndarray  # (R, 4, 2) footprint grown by half the spacing
    clearance: np.ndarray  # (1, 4, 2) finger clearance grown by half the spacing
    radius: float  # bounding radius of everything grown (m)


def _shape(kind: ObjectKind, clearance: Rect, spacing: float) -> _Shape:
    body = _local_corners(kind.footprint, spacing / 2)
    grown_clearance = _local_corners((clearance,), spacing / 2)
    radius = float(np.linalg.norm(np.concatenate([body, grown_clearance]), axis=2).max())
    exact = _local_corners((*kind.footprint, clearance), 0.0)
    return _Shape(exact, body, grown_clearance, radius)


def _conflict(shape_a: _Shape, a: Placement, shape_b: _Shape, b: Placement) -> bool:
    """Whether a's footprint meets b's footprint or clearance, or a's clearance b's footprint."""
    if math.hypot(a.x - b.x, a.y - b.y) > shape_a.radius + shape_b.radius:
        return False
    body_a, body_b = _to_table(shape_a.body, a), _to_table(shape_b.body, b)
    clear_a, clear_b = _to_table(shape_a.clearance, a), _to_table(shape_b.clearance, b)
    pairs = [(p, q) for p in body_a for q in (*body_b, *clear_b)]
    pairs += [(p, q) for p in clear_a for q in body_b]
    return any(_overlap(p, q) for p, q in pairs)


def clearance_rect(kind: ObjectKind, design_name: str, config: WorldConfig) -> Rect:
    """The object-frame area the open fingers sweep at the design's grasp (axis-aligned)."""
    d = kind.design(design_name)
    g = config.gripper
    along = g.opening / 2 + g.finger_thickness
    across = g.finger_width / 2
    if d.closes_across:
        return Rect(d.x, d.y, across, along)
    return Rect(d.x, d.y, along, across)


def size_problem(kind: ObjectKind, config: WorldConfig) -> str | None:
    """Why this cell cannot pick `kind` at its size (the end of a sentence), or None.

    The open pads must clear it at its grasp and, closed on it, stand wider apart than
    `success_width` (a success is judged by that gap); and it must lie whole in camera 1's
    view, with its finger clearance, at any yaw about the table's centre.
    """
    design_name = kind.design_name(config.optimum)
    g = config.gripper
    width = kind.grip_width(design_name, g.finger_width)
    if width >= g.opening:
        return f"is {width:.4g} m wide at its grasp: the gripper opens {g.opening:.4g} m"
    if width <= g.success_width:
        return f"is {width:.4g} m wide at its grasp: success needs a gap > {g.success_width:.4g} m"
    outline = _local_corners((*kind.footprint, clearance_rect(kind, design_name, config)), 0.0)
    reach = float(np.linalg.norm(outline, axis=2).max())
    limit = config.scene.view_extent / 2 - config.scene.view_margin
    if reach > limit:
        return f"reaches {reach:.4g} m from its centre: camera 1 sees {limit:.4g} m around it"
    return None


def _fits(
    shape: _Shape, place: Placement, placed: list[tuple[_Shape, Placement]], cfg: WorldConfig
) -> bool:
    limit = cfg.scene.view_extent / 2 - cfg.scene.view_margin
    if np.abs(_to_table(shape.exact, place)).max() > limit:
        return False
    return not any(_conflict(shape, place, other, there) for other, there in placed)


def sample_placements(
    rng: np.random.Generator, objects: Sequence[tuple[ObjectKind, str]], config: WorldConfig
) -> list[Placement]:
    """A placement for each of `objects` ((kind, design name) pairs), drawn from `rng`
    (centres uniform in the workspace, yaw uniform)."""
    shapes = {
        (kind.name, kind.scale, design): _shape(
            kind, clearance_rect(kind, design, config), config.scene.spacing
        )
        for kind, design in objects
    }
    outlines = [shapes[kind.name, kind.scale, design] for kind, design in objects]
    half = config.scene.workspace_half
    for _scene in range(_TRIES_PER_SCENE):
        placed: list[tuple[_Shape, Placement]] = []
        for shape in outlines:
            for _try in range(_TRIES_PER_OBJECT):
                x, y = rng.uniform(-half, half, size=2)
                place = Placement(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
                if _fits(shape, place, placed, config):
                    placed.append((shape, place))
                    break
            else:
                break
        if len(placed) == len(objects):
            return [place for _, place in placed]
    names = " and ".join(sorted({kind.name for kind, _ in objects}))
    raise ConfigError(
        f"cannot place {len(objects)} {names} objects in the workspace; make it larger"
    )
