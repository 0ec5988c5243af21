"""Print the hull colours of siamgrasp/sim/assets/ycb/scans.json from the full YCB bundle.

Each hull's colour is the area-weighted mean texture colour of the scan's textured mesh
faces nearest that hull: each face is sampled at its centre's texture coordinate, and is
nearest the hull whose planes it lies least outside of. The bundle (textured.obj and
texture_map.png per object) is not shipped; point this at a copy of it:

    .venv/bin/python scripts/ycb_colours.py [/work/shared/assets/ycb]
"""

import sys
from pathlib import Path

import cv2
import numpy as np

from siamgrasp.sim.ycb import SCANS, hull_paths, read_stl_triangles


def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(faces' corners (F, 3, 3), faces' centre texture coordinates (F, 2)) of an OBJ file."""
    vertices, uvs, faces = [], [], []
    for line in path.read_text().splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "v":
            vertices.append([float(v) for v in fields[1:4]])
        elif fields[0] == "vt":
            uvs.append([float(v) for v in fields[1:3]])
        elif fields[0] == "f":
            faces.append([[int(i) - 1 for i in f.split("/")[:2]] for f in fields[1:4]])
    index = np.array(faces)
    return np.array(vertices)[index[:, :, 0]], np.array(uvs)[index[:, :, 1]].mean(axis=1)


def _outside(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """How far each point lies outside a convex hull given by its triangles (m; <= 0 inside)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    normals = np.cross(b - a, c - a)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inward = np.einsum("ij,ij->i", triangles.reshape(-1, 3).mean(axis=0) - a, normals) > 0
    normals[inward] *= -1
    return np.einsum("pij,ij->pi", points[:, None, :] - a[None], normals).max(axis=1)


def hull_colours(bundle: Path, folder: str) -> list[tuple[float, float, float]]:
    corners, uv = _read_obj(bundle / folder / folder / "textured.obj")
    texture = cv2.imread(str(bundle / folder / folder / "texture_map.png"))[:, :, ::-1] / 255.0
    rows, cols = texture.shape[:2]
    col = np.clip((uv[:, 0] * cols).astype(int), 0, cols - 1)
    row = np.clip(((1.0 - uv[:, 1]) * rows).astype(int), 0, rows - 1)  # v counts upward
    colour = texture[row, col]
    area = np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    centres = corners.mean(axis=1)
    hulls = [read_stl_triangles(p) for p in hull_paths(SCANS[folder])]
    nearest = np.stack([_outside(centres, h) for h in hulls], axis=1).argmin(axis=1)
    means = []
    for i in range(len(hulls)):
        w = area * (nearest == i)
        means.append(tuple(round(float(v), 3) for v in (colour * w[:, None]).sum(axis=0) / w.sum()))
    return means


def main() -> None:
    bundle = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/assets/ycb")
    for folder in SCANS:
        print(folder, hull_colours(bundle, folder))


if __name__ == "__main__":
    main()
