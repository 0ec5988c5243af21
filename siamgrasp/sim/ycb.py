"""Scanned YCB objects: their convex collision hulls, turned into the object frame.

The YCB Object and Model Set (B. Calli et al., "Benchmarking in Manipulation Research: The
YCB Object and Model Set and Benchmarking Protocols", IEEE RAM 2015; CC BY 4.0), Google 16k
scans, with the CoACD convex hulls of elpis-lab/YCB_Dataset (MIT). The package ships only the
hulls (`assets/ycb/<folder>/textured_coacd_<i>.stl`, each folder with both licence notices):
they are what collides and also what the cameras see, each hull in one colour (`Scan`).

A scan's own frame has the table plane near z = 0 (the hulls dip 1.3-1.9 mm below it) and
the object's long axis at some yaw. `object_hulls` turns and shifts the hulls into the frame
of objects.py: the principal axis of the hull vertices seen from above becomes x (pointing
toward the scan's `front`), the origin is the centre of their bounding box seen from above,
and the lowest hull vertex rests on z = 0.
"""

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

ASSET_DIR = Path(__file__).with_name("assets") / "ycb"
_HULL_PREFIX = "textured_coacd_"


@dataclass(frozen=True)
class Scan:
    """One scanned object: where its hulls are, and the facts they do not hold."""

    folder: str  # under ASSET_DIR
    mass: float  # kg (the YCB set's measured mass)
    front: tuple[float, float]  # scan-frame xy direction toward the end that becomes +x
    # RGB of each hull, in file order: the area-weighted mean texture colour of the part of
    # the scan's 16k-triangle surface nearest that hull (scripts/ycb_colours.py prints them).
    colours: tuple[tuple[float, float, float], ...]


def _load_scans() -> dict[str, Scan]:
    facts = json.loads((ASSET_DIR / "scans.json").read_text())
    return {
        folder: Scan(
            folder,
            float(f["mass"]),
            (float(f["front"][0]), float(f["front"][1])),
            tuple((float(r), float(g), float(b)) for r, g, b in f["colours"]),
        )
        for folder, f in facts.items()
        if not folder.startswith("_")
    }


SCANS: dict[str, Scan] = _load_scans()  # assets/ycb/scans.json, one entry per shipped scan


@dataclass(frozen=True)
class Hulls:
    """A scan's hulls in the object frame."""

    vertices: tuple[np.ndarray, ...]  # (V_i, 3) each, object frame (m)
    density: float  # kg/m^3: uniform over the hulls, giving the scan's mass


def hull_paths(scan: Scan) -> list[Path]:
    """The scan's hull files, in their numbered order."""
    folder = ASSET_DIR / scan.folder
    paths = sorted(
        folder.glob(f"{_HULL_PREFIX}*.stl"), key=lambda p: int(p.stem[len(_HULL_PREFIX) :])
    )
    if not paths:
        raise FileNotFoundError(f"no {_HULL_PREFIX}*.stl under {folder}")
    return paths


def read_stl_triangles(path: Path) -> np.ndarray:
    """The triangles (F, 3, 3) of a binary STL file (m)."""
    data = path.read_bytes()
    (count,) = struct.unpack_from("<I", data, 80)
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    if len(data) != 84 + count * record.itemsize:
        raise ValueError(f"{path} is not a binary STL file of {count} triangles")
    return np.frombuffer(data, record, count, 84)["corners"].astype(float)


def _distinct(points: np.ndarray) -> np.ndarray:
    """The distinct rows of `points`, in first-seen order."""
    _, first = np.unique(points, axis=0, return_index=True)
    return points[np.sort(first)]


def hull_volumes(vertices: tuple[np.ndarray, ...]) -> list[float]:
    """The volume of each vertex set's convex hull (m^3), as MuJoCo computes it for a mesh
    geom's inertia: the mass of that geom at density 1."""
    meshes = "".join(
        f'<mesh name="h{i}" vertex="{" ".join(map(repr, v.ravel().tolist()))}"/>'
        for i, v in enumerate(vertices)
    )
    bodies = "".join(
        f'<body><geom type="mesh" mesh="h{i}" density="1"/></body>' for i in range(len(vertices))
    )
    xml = f"<mujoco><asset>{meshes}</asset><worldbody>{bodies}</worldbody></mujoco>"
    return mujoco.MjModel.from_xml_string(xml).body_mass[1:].tolist()


def object_hulls(scan: Scan) -> Hulls:
    """The scan's hulls in the object frame (see the module docstring), with their density."""
    raw = [_distinct(read_stl_triangles(p).reshape(-1, 3)) for p in hull_paths(scan)]
    if len(raw) != len(scan.colours):
        raise ValueError(f"{scan.folder}: {len(raw)} hulls but {len(scan.colours)} colours")
    points = np.concatenate(raw)
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, vectors = np.linalg.eigh(xy.T @ xy)
    c, s = vectors[:, -1] if vectors[:, -1] @ scan.front >= 0 else -vectors[:, -1]
    turn = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # the long axis onto x
    low, high = (points @ turn.T).min(axis=0), (points @ turn.T).max(axis=0)
    shift = np.array([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    vertices = tuple(v @ turn.T + shift for v in raw)
    return Hulls(vertices, scan.mass / sum(hull_volumes(vertices)))
