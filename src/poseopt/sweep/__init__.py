"""Sweeps: many cases of a scenario (axes of its fields x methods) run as tasks on Dask."""

from poseopt.sweep.spec import Case, Sweep, check_axes, read_sweep

__all__ = ["Case", "Sweep", "check_axes", "read_sweep"]
