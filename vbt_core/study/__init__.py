"""The paper's study in simulation, as plain data and pure functions: what is run at each
scale (plan.py), what its numbers say about each claim (claims.py, on the
seed-aware intervals of intervals.py), and how they are drawn
and written up (figures.py, report.py). app/services/reproduce.py runs it against the store."""

from vbt_core.study.plan import DATASETS, GRID, SCALES, Scale

__all__ = ["DATASETS", "GRID", "SCALES", "Scale"]
