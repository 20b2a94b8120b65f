"""The comparison table printed by ``poseopt compare``."""
from __future__ import annotations

from typing import Any


def comparison_table(summaries: dict[str, dict[str, Any]], reference: str = "ik") -> str:
    """Energy, share of the reference method (A), duration, errors and solve time, one row a method."""
    e_ref = summaries[reference]["energy_J"] if reference in summaries else None
    head = ("method", "energy J", "loss J", "mech J", "E-dV J", "no-regen J", "of A", "duration s",
            "RMSE m", "max err m", "solve s")
    rows = [head]
    for name, s in summaries.items():
        share = f"{100 * s['energy_J'] / e_ref:.1f} %" if e_ref else "-"
        rows.append((
            name, f"{s['energy_J']:.1f}", f"{s['energy_loss_J']:.1f}", f"{s['energy_mech_J']:.1f}",
            f"{s['energy_J'] - s['energy_potential_change_J']:.1f}", f"{s['energy_no_regen_J']:.1f}", share,
            f"{s['duration_s']:.2f}", f"{s['rmse_m']:.2e}", f"{s['max_error_dense_m']:.2e}", f"{s['solve_time_s']:.2f}",
        ))
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
