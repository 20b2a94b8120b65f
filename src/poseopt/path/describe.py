"""One-line descriptions of a path and its timing law, for ``validate`` and the reports."""

from __future__ import annotations

import numpy as np

from poseopt.path.spline import ReferencePath

_WHAT = {"gcode": "program", "dxf": "drawing", "waypoints": "waypoints", "reference": "built-in path"}
_BLOCKS = {"gcode": "motion blocks", "dxf": "entities", "waypoints": "pieces", "reference": "pieces"}


def describe_path(path: ReferencePath) -> str:
    """Length, blocks, blends of a path: '8.150 m (programmed 8.195 m, 7 pieces; 6 corners blended ...)'."""
    layout = path.layout
    if layout is None:
        return f"path {path.length:.4g} m"
    parts = [f"{_WHAT.get(layout.kind, layout.kind)} of {layout.blocks} {_BLOCKS.get(layout.kind, 'pieces')}"]
    if layout.blends:
        deviation = max(b.deviation for b in layout.blends)
        limited = sum(b.limited for b in layout.blends)
        parts.append(
            f"{len(layout.blends)} corners blended within {layout.tolerance * 1e3:g} mm (largest deviation "
            f"{deviation * 1e3:.3g} mm{f', {limited} limited by a short neighbour' if limited else ''}), "
            f"{layout.blend_shortening * 1e3:.3g} mm shorter than programmed"
        )
    elif layout.sharp_corners:
        parts.append(f"{layout.sharp_corners} sharp corners (blend_tolerance = 0)")
    kappa = np.linalg.norm(path.curvature_vector(np.linspace(0.0, path.length, 200001)), axis=1)
    parts.append(f"smallest radius {1e3 / max(kappa.max(), 1e-300):.3g} mm")
    return f"path {path.length:.4f} m, {layout.programmed_length:.4f} m programmed; " + "; ".join(parts)


def describe_timing(timing, law: str, override: float = 1.0) -> str:
    """'ramped: 45 s, feed 0.186 m/s' or 'feed: 12.3 s feed-limited, ...'."""
    if law == "feed":
        at = f" at {override:.0%} feed override" if override != 1.0 else ""
        limits = timing.zone_limits
        programmed = timing.programmed[np.isfinite(timing.programmed)]
        slowed = np.sum(timing.zone_limits < programmed - 1e-12) if len(programmed) == len(limits) else 0
        return (
            f'law "feed": {timing.duration:.4g} s feed-limited (programmed feeds{at} {programmed.min():.3g}-'
            f"{programmed.max():.3g} m/s, planned up to {timing.feed:.3g} m/s; {slowed} of {len(limits)} zones "
            f"slowed by curvature; a <= {timing.max_acceleration:g} m/s^2, jerk <= {timing.max_jerk:g} m/s^3)"
        )
    return f'law "{law}": {timing.duration:g} s, feed {timing.feed:.3g} m/s'


__all__ = ["describe_path", "describe_timing"]
