"""The T-shirt as a triangle mesh: a torso and two sleeves cut from one regular grid.

The mesh is flat (z = 0) in the shirt's own frame: x runs from the hem (x = 0) to the
collar, y across the chest. The flex built from it keeps every edge at its flat length,
so the flat mesh is the cloth's rest shape; crumpling happens later, in the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ShirtShape:
    """Sizes in metres. The sleeves stick out sideways at the collar end of the torso."""

    length: float = 0.27
    width: float = 0.24
    sleeve_length: float = 0.09
    sleeve_width: float = 0.09
    spacing: float = 0.03


def shirt_mesh(shape: ShirtShape = ShirtShape()) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) centred on the torso's middle, and triangles (M, 3) of vertex ids."""
    s = shape.spacing
    nx = int(round(shape.length / s)) + 1
    half_torso = int(round(shape.width / 2 / s))
    half_all = half_torso + int(round(shape.sleeve_length / s))
    sleeve_rows = int(round(shape.sleeve_width / s))

    def inside(i: int, j: int) -> bool:
        return abs(j) <= half_torso or (i >= nx - 1 - sleeve_rows and abs(j) <= half_all)

    index: dict[tuple[int, int], int] = {}
    points = []
    for i in range(nx):
        for j in range(-half_all, half_all + 1):
            if inside(i, j):
                index[(i, j)] = len(points)
                points.append((i * s, j * s, 0.0))
    triangles = []
    for i in range(nx - 1):
        for j in range(-half_all, half_all):
            corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
            if all(c in index for c in corners):
                a, b, c, d = (index[c] for c in corners)
                # Alternate the diagonal so the cloth folds the same way in both directions.
                if (i + j) % 2 == 0:
                    triangles += [(a, b, c), (a, c, d)]
                else:
                    triangles += [(a, b, d), (b, c, d)]
    vertices = np.asarray(points, dtype=np.float64)
    vertices[:, 0] -= shape.length / 2
    return vertices, np.asarray(triangles, dtype=np.int64)
