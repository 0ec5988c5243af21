"""The object kinds and their designed optimum grasps: five built from MuJoCo primitives,
and scanned YCB objects built from their convex hulls (ycb.py); any kind at another size
(`scaled`, `WorldConfig.sizes`).

Object frame: origin on the table plane (the object rests with its bottom at local z = 0),
x along the object's length, z up. A design is a point on the object (object frame, m) and
the yaw of the grasp's closing axis in the object frame (rad; symmetric modulo pi).
"""

import functools
import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from siamgrasp.errors import ConfigError
from siamgrasp.sim.ycb import SCANS, Scan, object_hulls

# Colours (RGBA). The table colour lives here too so the scissors' loop holes can match it.
TABLE_RGBA = (0.62, 0.58, 0.52, 1.0)
_BLUE = (0.15, 0.35, 0.85, 1.0)
_RED = (0.9, 0.12, 0.08, 1.0)
_DARK = (0.08, 0.08, 0.1, 1.0)
_STEEL = (0.75, 0.78, 0.82, 1.0)
_ORANGE = (0.95, 0.5, 0.05, 1.0)
_GREEN = (0.1, 0.55, 0.25, 1.0)
_CREAM = (0.96, 0.94, 0.86, 1.0)
_BROWN = (0.45, 0.25, 0.1, 1.0)


@dataclass(frozen=True)
class Part:
    """One geom of an object.

    `kind` is "box" (size = half extents), "cylinder_x" (a cylinder along x: size = (radius,
    x_from, x_to)), "disc" (a vertical-axis cylinder: size = (radius, half height)) or "hull"
    (the convex hull of `vertices`, points in the part's frame at `pos`; size = ()).
    `density` in kg/m^3; a part with `collides=False` is visual only (a marking), one with
    `visible=False` collision only (a hull).
    """

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    density: float = 1000.0
    collides: bool = True
    visible: bool = True  # False: a collision-only hull, drawn by visual-only parts instead
    vertices: tuple[tuple[float, float, float], ...] = ()  # "hull" only (m)


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in the object frame: centre and half extents (m)."""

    cx: float
    cy: float
    hx: float
    hy: float


@dataclass(frozen=True)
class GraspDesign:
    """A designed optimum grasp: the point on the object and the closing-axis yaw."""

    x: float  # object frame (m)
    y: float  # object frame (m)
    axis_yaw: float  # closing-axis yaw in the object frame (rad)

    @property
    def closes_across(self) -> bool:
        """Whether the pads close across the object (along its y) rather than along its x.

        Designs close across x or along x; any other axis would need rotated rectangles.
        """
        if abs(math.cos(self.axis_yaw)) < 1e-9:
            return True
        if abs(math.sin(self.axis_yaw)) < 1e-9:
            return False
        raise ConfigError("a design's closing axis must be along or across its object")


@dataclass(frozen=True)
class ObjectKind:
    name: str
    parts: tuple[Part, ...]
    footprint: tuple[Rect, ...]  # union of rectangles covering the object seen from above
    designs: dict[str, GraspDesign]
    default_design: str
    scale: float = 1.0  # its size against the kind as built here (`scaled`)

    def design_name(self, name: str) -> str:
        """The key of the design `name` names: "center" means the kind's default design."""
        return self.default_design if name == "center" and name not in self.designs else name

    def design(self, name: str) -> GraspDesign:
        """The named design; "center" means the kind's default design."""
        return self.designs[self.design_name(name)]

    def grip_width(self, name: str, pad_width: float) -> float:
        """The object's extent along design `name`'s closing axis under pads `pad_width` wide
        centred on its point (m): what the open pads must clear, and the gap they close to.
        From the colliding parts seen from above (the footprint's rectangles bound hulls too
        loosely)."""
        d = self.design(name)
        # The band the pads cover along the object, and which coordinates run along it
        # (first) and along the closing axis (second).
        at, axes = (d.x, [0, 1]) if d.closes_across else (d.y, [1, 0])
        band = (at - pad_width / 2, at + pad_width / 2)
        spans = [_band_span(_outline_xy(p)[:, axes], *band) for p in self.parts if p.collides]
        spans = [span for span in spans if span is not None]
        if not spans:
            return 0.0
        return max(high for _, high in spans) - min(low for low, _ in spans)


def _outline_xy(part: Part) -> np.ndarray:
    """Points (N, 2) whose convex hull is the part seen from above (object frame, m)."""
    x, y = part.pos[0], part.pos[1]
    if part.kind == "box":
        hx, hy = part.size[0], part.size[1]
        return np.array([(x + sx * hx, y + sy * hy) for sx in (-1, 1) for sy in (-1, 1)])
    if part.kind == "cylinder_x":
        r, x0, x1 = part.size
        return np.array([(x + end, y + sy * r) for end in (x0, x1) for sy in (-1, 1)])
    if part.kind == "disc":
        # A 64-gon: its chords fall short of the circle's by 0.1 % at most.
        angles = np.linspace(0.0, 2 * math.pi, 64, endpoint=False)
        return np.stack([x + part.size[0] * np.cos(angles), y + part.size[0] * np.sin(angles)], 1)
    if part.kind == "hull":
        return np.array(part.vertices)[:, :2] + np.array([x, y])
    raise ValueError(f"unknown part kind {part.kind!r}")


def _band_span(points: np.ndarray, low: float, high: float) -> tuple[float, float] | None:
    """The span of the second coordinate over the convex hull of `points` (N, 2) where its
    first lies in [low, high]; None if the band misses it. That piece of the hull is the hull
    of the points inside the band and of where the band's two edges cross it."""
    inside = points[(points[:, 0] >= low) & (points[:, 0] <= high), 1].tolist()
    edges = [span for span in (_section(points, low), _section(points, high)) if span]
    values = inside + [v for span in edges for v in span]
    return (min(values), max(values)) if values else None


def _section(points: np.ndarray, at: float) -> tuple[float, float] | None:
    """The span of the second coordinate where the line "first coordinate = at" crosses the
    convex hull of `points` (N, 2); None if it misses. The hull's boundary is made of
    segments between points, so the span's ends lie on some pair's segment."""
    u, v = points[:, 0], points[:, 1]
    low, high = u[:, None] <= at, u[None, :] >= at
    i, j = np.nonzero(low & high)
    if not len(i):
        return None
    du = u[j] - u[i]
    t = np.divide(at - u[i], du, out=np.zeros_like(du), where=du > 0)
    crossings = v[i] + t * (v[j] - v[i])
    return float(crossings.min()), float(crossings.max())


_ACROSS = math.pi / 2  # closing axis across an object that lies along x


def _cylinder() -> ObjectKind:
    # A 3 cm x 17 cm wooden dowel (600 kg/m^3: 72 g) with a red cap on its +x ("right") end.
    r, half = 0.015, 0.085
    cap = 0.015
    parts = (
        Part("cylinder_x", (r, -half, half - cap), (0, 0, r), _BLUE, 600.0),
        Part("cylinder_x", (r, half - cap, half), (0, 0, r), _RED, 600.0),
    )
    designs = {
        "center": GraspDesign(0.0, 0.0, _ACROSS),
        "left": GraspDesign(-0.05, 0.0, _ACROSS),  # toward the unmarked end
        "right": GraspDesign(0.05, 0.0, _ACROSS),  # toward the red cap
    }
    return ObjectKind("cylinder", parts, (Rect(0, 0, half, r),), designs, "center")


def _pen() -> ObjectKind:
    # A 1 cm x 14 cm pen (12 g) with a black cap on its +x end; grasped at its balance point.
    r, half = 0.005, 0.07
    parts = (
        Part("cylinder_x", (r, -half, half - 0.03), (0, 0, r), _GREEN, 1100.0),
        Part("cylinder_x", (r, half - 0.03, half), (0, 0, r), _DARK, 1100.0),
    )
    designs = {"default": GraspDesign(0.0, 0.0, _ACROSS)}
    return ObjectKind("pen", parts, (Rect(0, 0, half, r),), designs, "default")


def _scissors() -> ObjectKind:
    # Closed steel blades (10 cm) on +x, pivot at the origin, two orange plastic loops on -x;
    # 6 mm thick, 75 g. Grasped across the blades just past the pivot, 4 mm from the centre
    # of mass.
    t = 0.003  # half thickness
    loop_r, loop_x, loop_y = 0.018, -0.045, 0.02
    # Collision: one box for blades and neck, one for both loops (a hull fills the gap
    # between the loops, as the YCB scissors' hulls do); the round loops are drawn on top.
    loops_hx, loops_hy = loop_r, loop_y + loop_r
    parts = (
        Part("box", (0.0625, 0.008, t), (0.0375, 0, t), _STEEL, 5000.0),
        Part("box", (loops_hx, loops_hy, t), (loop_x, 0, t), _ORANGE, 1000.0, visible=False),
        Part("disc", (loop_r, t), (loop_x, loop_y, t), _ORANGE, collides=False),
        Part("disc", (loop_r, t), (loop_x, -loop_y, t), _ORANGE, collides=False),
        Part("disc", (0.01, 0.0002), (loop_x, loop_y, 2 * t), TABLE_RGBA, collides=False),
        Part("disc", (0.01, 0.0002), (loop_x, -loop_y, 2 * t), TABLE_RGBA, collides=False),
        Part("disc", (0.006, 0.0004), (0, 0, 2 * t), _DARK, collides=False),
    )
    footprint = (Rect(0.0375, 0, 0.0625, 0.008), Rect(loop_x, 0, loops_hx, loops_hy))
    designs = {"default": GraspDesign(0.025, 0.0, _ACROSS)}
    return ObjectKind("scissors", parts, footprint, designs, "default")


def _utensil(
    name: str,
    head: Part,
    handle: Part,
    marking: Part,
    design_x: float,
) -> ObjectKind:
    """A round head (a disc part) on +x and a box handle toward -x, seen from above as a
    square and a bar; grasped across the handle at `design_x` (object frame, m)."""
    head_r, head_x = head.size[0], head.pos[0]
    handle_x, handle_hx, handle_hy = handle.pos[0], handle.size[0], handle.size[1]
    footprint = (Rect(head_x, 0, head_r, head_r), Rect(handle_x, 0, handle_hx, handle_hy))
    designs = {"default": GraspDesign(design_x, 0.0, _ACROSS)}
    return ObjectKind(name, (head, handle, marking), footprint, designs, "default")


def _ladle() -> ObjectKind:
    # A 24 cm ladle, ~140 g: a steel bowl (8 cm across) on +x and a black 16 cm handle, flat
    # bottomed so it lies still. Grasped across the handle next to the bowl, 6 mm from the
    # centre of mass (x = 11 mm), so the hold stays nearly level.
    bowl_x = 0.07
    return _utensil(
        "ladle",
        Part("disc", (0.04, 0.012), (bowl_x, 0, 0.012), _STEEL, 600.0),
        Part("box", (0.08, 0.008, 0.005), (-0.05, 0, 0.005), _DARK, 2700.0),
        Part("disc", (0.032, 0.0004), (bowl_x, 0, 0.024), (0.5, 0.52, 0.56, 1), collides=False),
        design_x=0.005,
    )


def _rice_paddle() -> ObjectKind:
    # A 23 cm cream plastic rice paddle, ~85 g: an 8 cm blade on +x and a 15 cm handle.
    # Grasped across the handle where it meets the blade, 8 mm from the centre of mass.
    return _utensil(
        "rice_paddle",
        Part("disc", (0.04, 0.004), (0.06, 0, 0.004), _CREAM, 1000.0),
        Part("box", (0.075, 0.011, 0.006), (-0.045, 0, 0.006), _CREAM, 1000.0),
        Part("box", (0.01, 0.0111, 0.0061), (-0.11, 0, 0.006), _BROWN, collides=False),
        design_x=0.0,
    )


def _scanned(name: str, scan: Scan, design: GraspDesign) -> ObjectKind:
    """A YCB kind: one part per convex hull, which both collides and is drawn, at a uniform
    density giving the scan's mass (MuJoCo computes the inertia from the hulls); one
    footprint rectangle per hull, bounding its vertices seen from above."""
    hulls = object_hulls(scan)
    parts, footprint = [], []
    for vertices, rgb in zip(hulls.vertices, scan.colours, strict=True):
        points = tuple((float(x), float(y), float(z)) for x, y, z in vertices)
        parts.append(Part("hull", (), (0.0, 0.0, 0.0), (*rgb, 1.0), hulls.density, vertices=points))
        low, high = vertices[:, :2].min(axis=0), vertices[:, :2].max(axis=0)
        (cx, cy), (hx, hy) = (low + high) / 2, (high - low) / 2
        footprint.append(Rect(float(cx), float(cy), float(hx), float(hy)))
    return ObjectKind(name, tuple(parts), tuple(footprint), {"default": design}, "default")


def _ycb_marker() -> ObjectKind:
    # A 12 cm whiteboard marker (16 g), cap on +x: grasped across its middle, 1 mm from the
    # centre of mass.
    return _scanned("ycb_marker", SCANS["large_marker"], GraspDesign(0.0, 0.0, _ACROSS))


def _ycb_spoon() -> ObjectKind:
    # A 20 cm spoon (30 g), bowl on +x: grasped across the neck where the handle meets the
    # shank, 8 mm behind the centre of mass (its hold is the most level there).
    return _scanned("ycb_spoon", SCANS["spoon"], GraspDesign(0.0, 0.0, _ACROSS))


def _ycb_scissors() -> ObjectKind:
    # 20 cm scissors (82 g), blades on +x, pivot near the origin. The hulls fill the loops
    # (they hold 2.2 times the scan's volume), which puts the centre of mass 4 cm behind the
    # pivot, where a grasp across the blades droops some 50 degrees: grasped across the
    # (filled) loops at the centre of mass instead, at the middle of the section there; the
    # pads close at about 72 mm of their 80 mm opening.
    return _scanned("ycb_scissors", SCANS["scissors"], GraspDesign(-0.04, -0.0015, _ACROSS))


def _ycb_banana() -> ObjectKind:
    # A 20 cm banana (66 g), stem on +x, its middle bowed toward +y: grasped across the
    # middle at the centre of mass's x, at the centre of the section there (the centre of mass
    # itself lies 1 cm toward the inside of the bow, along the closing axis).
    return _scanned("ycb_banana", SCANS["banana"], GraspDesign(0.0, 0.016, _ACROSS))


KINDS: dict[str, ObjectKind] = {
    k.name: k
    for k in (
        _cylinder(),
        _pen(),
        _scissors(),
        _ladle(),
        _rice_paddle(),
        _ycb_marker(),
        _ycb_spoon(),
        _ycb_scissors(),
        _ycb_banana(),
    )
}


def scaled(kind: ObjectKind, scale: float) -> ObjectKind:
    """`kind` at `scale` times its size: every length of its parts, footprint and designs,
    about the object frame's origin (the centre stays the centre; a design 5 cm toward one end
    lies 5 cm x scale toward it). One scale for all three axes, so that a disc stays a disc and
    each kind keeps its proportions; densities stay, and MuJoCo's mass follows from them.
    Scale 1 is the kind itself (the same object: a default world builds nothing new)."""
    if scale == 1.0:
        return kind
    return replace(
        kind,
        parts=tuple(_scaled_part(part, scale) for part in kind.parts),
        footprint=tuple(
            Rect(*(scale * v for v in (r.cx, r.cy, r.hx, r.hy))) for r in kind.footprint
        ),
        designs={
            name: GraspDesign(scale * d.x, scale * d.y, d.axis_yaw)
            for name, d in kind.designs.items()
        },
        scale=kind.scale * scale,
    )


def _scaled_part(part: Part, scale: float) -> Part:
    # Every entry of a part's size is a length, whichever its kind (see Part).
    return replace(
        part,
        size=tuple(scale * v for v in part.size),
        pos=(scale * part.pos[0], scale * part.pos[1], scale * part.pos[2]),
        vertices=tuple((scale * x, scale * y, scale * z) for x, y, z in part.vertices),
    )


@functools.cache
def sized(kind: str, scale: float) -> ObjectKind:
    """Kind `kind` at `scale`, built once: the slots of one size share it."""
    return scaled(KINDS[kind], scale)


def design_names(kind: str) -> tuple[str, ...]:
    """The design names of a kind (empty for an unknown kind)."""
    return tuple(KINDS[kind].designs) if kind in KINDS else ()


class Jaws(Protocol):
    """The gripper's sizes an object's geometry is measured against (m); config.py's
    GripperConfig is one (this module imports no config: the config checks with it)."""

    opening: float  # gap of the open pads
    finger_width: float  # pad width, across the closing axis
    finger_thickness: float  # pad thickness, along it
    success_width: float  # a closed gap wider than this holds an object


def rect_corners(rects: tuple[Rect, ...], grow: float) -> np.ndarray:
    """Corners (R, 4, 2) of each rectangle grown by `grow`, in the object frame."""
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    return np.stack([signs * (r.hx + grow, r.hy + grow) + np.array([r.cx, r.cy]) for r in rects])


def clearance_rect(kind: ObjectKind, design_name: str, jaws: Jaws) -> Rect:
    """The object-frame area the open fingers sweep at the design's grasp (axis-aligned)."""
    d = kind.design(design_name)
    along = jaws.opening / 2 + jaws.finger_thickness
    across = jaws.finger_width / 2
    if d.closes_across:
        return Rect(d.x, d.y, across, along)
    return Rect(d.x, d.y, along, across)


def size_problem(kind: ObjectKind, optimum: str, jaws: Jaws, view_limit: float) -> str | None:
    """Why `jaws` cannot pick `kind` at its size at design `optimum`, or camera 1 see it whole
    (the end of a sentence); None when nothing stands in the way.

    The open pads must clear it at its grasp and, closed on it, stand wider apart than
    `success_width` (a success is judged by that gap); and it must lie whole within
    `view_limit` of the view's centre (m), with its finger clearance, at any yaw.
    """
    design_name = kind.design_name(optimum)
    width = kind.grip_width(design_name, jaws.finger_width)
    if width >= jaws.opening:
        return f"is {width:.4g} m wide at its grasp: the gripper opens {jaws.opening:.4g} m"
    if width <= jaws.success_width:
        return (
            f"is {width:.4g} m wide at its grasp: success needs a gap > {jaws.success_width:.4g} m"
        )
    outline = rect_corners((*kind.footprint, clearance_rect(kind, design_name, jaws)), 0.0)
    reach = float(np.linalg.norm(outline, axis=2).max())
    if reach > view_limit:
        return f"reaches {reach:.4g} m from its centre: camera 1 sees {view_limit:.4g} m around it"
    return None
