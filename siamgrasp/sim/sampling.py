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
from siamgrasp.sim.objects import ObjectKind, Rect, clearance_rect, rect_corners

_TRIES_PER_OBJECT = 200
_TRIES_PER_SCENE = 50


@dataclass(frozen=True)
class Placement:
    x: float  # m
    y: float  # m
    yaw: float  # rad, object x axis from table +x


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
    body = rect_corners(kind.footprint, spacing / 2)
    grown_clearance = rect_corners((clearance,), spacing / 2)
    radius = float(np.linalg.norm(np.concatenate([body, grown_clearance]), axis=2).max())
    exact = rect_corners((*kind.footprint, clearance), 0.0)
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


def _fits(
    shape: _Shape, place: Placement, placed: list[tuple[_Shape, Placement]], cfg: WorldConfig
) -> bool:
    limit = cfg.scene.view_limit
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
            kind, clearance_rect(kind, design, config.gripper), config.scene.spacing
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
