"""The comparison table printed by ``poseopt compare``, beside the paper's own figures."""

from __future__ import annotations

from typing import Any

# The paper's results (Sect. 7, Fig. 11): share of A's energy and duration; C "circa 0.37 kJ" of 4.6.
PAPER = {
    "ik": {"share": "100 %", "energy": "4.6 kJ", "duration": "45"},
    "energy-ik": {"share": "13.5 %", "energy": "0.62 kJ", "duration": "45"},
    "mppo": {"share": "~8 %", "energy": "0.37 kJ", "duration": "45"},
    "smppo": {"share": "4.78 %", "energy": "0.22 kJ", "duration": "25.1"},
}

COLUMNS = (
    "method",
    "spent J",  # E - dV, the energy really spent: the headline
    "of A",
    "E J",  # the paper's E, with regeneration
    "E of A",
    "paper",
    "loss J",
    "mech J",
    "dV J",
    "no-regen J",
    "duration s",
    "paper s",
    "RMSE m",
    "max err m",
    "solve s",
    "step ms",
    "cpu ms",
    "steps by",
)


def spent(summary: dict[str, Any]) -> float:
    """E - dV [J]: the energy really spent (what the drives lose; what is stored at the end is not spent)."""
    return summary["energy_J"] - summary["energy_potential_change_J"]


def _share(value: float, of: float | None) -> str:
    return f"{100 * value / of:.1f} %" if of else "-"


def paper_applies(scenario) -> bool:
    """Whether the paper's figures are a comparison for this scenario: on its reference path only
    and planar robot (another path -- a part, a contour -- or a robot in 3-D has nothing of the
    paper's to compare with)."""
    return "reference" in scenario.path_spec and not scenario.spatial


def comparison_rows(
    summaries: dict[str, dict[str, Any]], reference: str = "ik", paper: bool = True
) -> list[tuple[str, ...]]:
    """One row of strings a method: the energy spent (E - dV) and its share of A's, E and its
    share of A's beside the paper's share, the loss and mechanical parts, dV, E without
    regeneration, duration, errors, total solve time and median step time, wall and CPU, and what
    solved the steps (receding-horizon methods: "rti", real-time iterations, with "+dual" when
    their stationarity is checked too, or "ipopt"); the paper's columns "-" unless ``paper``."""
    ref = summaries.get(reference)
    spent_ref, e_ref = (spent(ref), ref["energy_J"]) if ref else (None, None)
    rows = []
    for name, s in summaries.items():
        paper_row = PAPER.get(name, {}) if paper else {}
        step = s.get("step_ms", {}).get("median")
        cpu = s.get("step_cpu_ms", {}).get("median")  # (this process's CPU time: wall minus sharing the cores)
        rows.append(
            (
                name,
                f"{spent(s):.1f}",
                _share(spent(s), spent_ref),
                f"{s['energy_J']:.1f}",
                _share(s["energy_J"], e_ref),
                paper_row.get("share", "-"),
                f"{s['energy_loss_J']:.1f}",
                f"{s['energy_mech_J']:.1f}",
                f"{s['energy_potential_change_J']:+.1f}",
                f"{s['energy_no_regen_J']:.1f}",
                f"{s['duration_s']:.2f}",
                paper_row.get("duration", "-"),
                f"{s['rmse_m']:.2e}",
                f"{s['max_error_dense_m']:.2e}",
                f"{s['solve_time_s']:.1f}",
                f"{step:.0f}" if step is not None else "-",
                f"{cpu:.0f}" if cpu is not None else "-",
                _solver(s),
            )
        )
    return rows


def _solver(summary: dict[str, Any]) -> str:
    solver = summary.get("solver")
    if solver is None:
        return "-"
    return f"{solver}+dual" if solver == "rti" and summary.get("rti_dual_tol") else str(solver)


def comparison_table(summaries: dict[str, dict[str, Any]], reference: str = "ik", paper: bool = True) -> str:
    """The rows of :func:`comparison_rows` as aligned text."""
    rows = [COLUMNS, *comparison_rows(summaries, reference, paper)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
