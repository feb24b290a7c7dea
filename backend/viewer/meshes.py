"""Triangle meshes viser has no primitive for: the circular rail (a torus) and the dish.

Vertices are in the node's own frame, in scene units; faces index them counter-clockwise
seen from outside.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def _grid_faces(rows: int, cols: int, *, wrap_rows: bool) -> NDArray[np.uint32]:
    """Two triangles per cell of a (rows x cols) vertex grid; columns always wrap."""
    faces = []
    last_row = rows if wrap_rows else rows - 1
    for i in range(last_row):
        i2 = (i + 1) % rows
        for j in range(cols):
            j2 = (j + 1) % cols
            a, b, c, d = i * cols + j, i2 * cols + j, i2 * cols + j2, i * cols + j2
            faces.append((a, b, c))
            faces.append((a, c, d))
    return np.asarray(faces, dtype=np.uint32)


def torus(
    radius: float, tube_radius: float, *, segments: int = 128, tube_segments: int = 12
) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A torus around the z axis (the rail): centre circle of ``radius`` in z = 0."""
    u = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)[:, None]
    v = np.linspace(0.0, 2.0 * np.pi, tube_segments, endpoint=False)[None, :]
    ring = radius + tube_radius * np.cos(v) + 0.0 * u
    vertices = np.stack(
        [
            ring * np.cos(u),
            ring * np.sin(u),
            np.broadcast_to(tube_radius * np.sin(v), ring.shape),
        ],
        axis=-1,
    ).reshape(-1, 3)
    return vertices.astype(np.float32), _grid_faces(segments, tube_segments, wrap_rows=True)


def paraboloid_dish(
    diameter: float, focal_length: float, *, rings: int = 12, segments: int = 48
) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A parabolic reflector opening along +y, vertex at the origin: y = r^2 / (4 f).

    The rim lies in the plane y = D^2 / (16 f). Draw it double-sided: it has no thickness.
    """
    r = np.linspace(0.0, 0.5 * diameter, rings + 1)[1:, None]
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)[None, :]
    rim = np.stack(
        [
            r * np.cos(a),
            np.broadcast_to(r**2 / (4.0 * focal_length), (rings, segments)),
            r * np.sin(a),
        ],
        axis=-1,
    ).reshape(-1, 3)
    vertices = np.vstack([np.zeros((1, 3)), rim])
    fan = [(0, 1 + (j + 1) % segments, 1 + j) for j in range(segments)]
    body = _grid_faces(rings, segments, wrap_rows=False) + 1
    faces = np.vstack([np.asarray(fan, dtype=np.uint32), body[:, ::-1]])
    return vertices.astype(np.float32), faces.astype(np.uint32)
