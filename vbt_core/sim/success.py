"""The task's success rule, in one place.

A shirt vertex counts as lifted when it is more than LIFT_CLEARANCE above the table top.
A vertex resting on the table sits 3 mm up (the cloth is 6 mm thick) and one on a folded
layer about 1 cm up; 5 cm is clear of any fold or crease the scenes start with. The episode
succeeds when more than SUCCESS_FRACTION of the vertices are lifted: the paper's "more than
80% of the shirt off the table". Vertices are spread evenly over the cloth (a regular grid),
so the vertex fraction is the area fraction.
"""

from __future__ import annotations

import numpy as np

LIFT_CLEARANCE = 0.05
SUCCESS_FRACTION = 0.8


def lift_fraction(vertices: np.ndarray, table_z: float) -> float:
    """Fraction of cloth vertices (N, 3) higher than LIFT_CLEARANCE above the table top."""
    return float(np.mean(vertices[:, 2] > table_z + LIFT_CLEARANCE))


def is_success(fraction: float) -> bool:
    return fraction > SUCCESS_FRACTION
