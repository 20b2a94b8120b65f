"""A sweep's energy-cycle-time figure and its report page (self-contained HTML, like compare's)."""

from __future__ import annotations

import html
from pathlib import Path
from typing import TYPE_CHECKING

from matplotlib.figure import Figure

from poseopt.report.figures import COLORS, save
from poseopt.report.files import write_atomic
from poseopt.report.html import STYLE, embedded_figure, html_table, versions_table

if TYPE_CHECKING:
    from poseopt.sweep.front import Pair, Series

STYLES = ("-", "--", ":", "-.")
MARKERS = ("o", "s", "^", "D", "v")


def fig_energy_cycle_time(series: list[Series], folder: Path, title: str = "") -> list[Path]:
    """Energy spent (E - dV) against cycle time: every case as a marker (hollow: not usable), each
    series' front as a line, its knee ringed; the cycle-time axis' value beside each point of a
    series that another axis traces (lambda of the paper's D)."""
    fig = Figure(figsize=(8.0, 5.2), layout="constrained")
    ax = fig.add_subplot()
    seen: dict[str, int] = {}
    for j, s in enumerate(series):
        k = seen[s.method] = seen.get(s.method, -1) + 1
        color = COLORS.get(s.method, "k")
        style, marker = STYLES[k % len(STYLES)], MARKERS[k % len(MARKERS)]
        good = [p for p in s.points if p.usable]
        bad = [p for p in s.points if not p.usable]
        ax.plot(  # every usable point in the order of cycle time, thin; the front over it, thick
            [p.cycle_time_s for p in good], [p.spent_J for p in good], style, color=color, lw=0.8, alpha=0.5
        )
        ax.plot([p.cycle_time_s for p in s.front], [p.spent_J for p in s.front], style, color=color, lw=2.5)
        ax.plot(
            [p.cycle_time_s for p in good],
            [p.spent_J for p in good],
            marker,
            color=color,
            ms=5,
            ls="none",
            label=s.label,
        )
        if bad:
            ax.plot(
                [p.cycle_time_s for p in bad],
                [p.spent_J for p in bad],
                marker,
                mfc="none",
                color=color,
                ms=7,
                ls="none",
                label=f"{s.label}: not usable ({', '.join(sorted({_why(p) for p in bad}))})",
            )
        if s.knee is not None:
            ax.plot(s.knee.cycle_time_s, s.knee.spent_J, "o", ms=14, mfc="none", color=color, mew=1.5)
        if s.axis and s.axis != "timing.duration":
            prefix = {"methods.smppo.feed_weight": "λ = ", "timing.feed_override": "× "}.get(s.axis, "")
            side = 1 if j % 2 == 0 else -1  # (every other series labelled on the left: the labels of two
            # series at the same cycle time, C and D over one override, stay apart)
            for i, p in enumerate(s.points):  # (staggered: points of one cycle time stay apart)
                ax.annotate(
                    prefix + p.value,
                    (p.cycle_time_s, p.spent_J),
                    textcoords="offset points",
                    xytext=(6 * side, -10 + 9 * (i % 3)),
                    ha="left" if side > 0 else "right",
                    color=color,
                    fontsize=7,
                )
    ax.set_xlabel("cycle time [s]")
    ax.set_ylabel("energy spent E - dV [J]")
    ax.set_title(title or "Energy against cycle time (thick: each series' front; ring: its knee)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return save(fig, folder, "energy_cycle_time")


def _why(p) -> str:
    if p.status not in ("ok", "degraded"):
        return p.status
    return "the path not done" if not p.done else "limits exceeded"


def front_rows(series: list[Series]) -> list[list[str]]:
    """Every point of every series: its axis value, cycle time, energy spent, dE/dT to the next
    usable point, whether it is on the front (and the knee), the marginal cost to the next front
    point, its status and case."""
    rows = []
    for s in series:
        usable = [p for p in s.points if p.usable]
        slope = {
            a.case: (b.spent_J - a.spent_J) / (b.cycle_time_s - a.cycle_time_s)
            for a, b in zip(usable, usable[1:])
            if b.cycle_time_s > a.cycle_time_s
        }
        costs = dict(zip((p.case for p in s.front), s.marginal_cost()))
        on_front = {p.case for p in s.front}
        for p in s.points:
            where = ("front, knee" if p is s.knee else "front") if p.case in on_front else ""
            rows.append(
                [
                    s.label,
                    f"{s.axis.rsplit('.', 1)[-1]} = {p.value}" if s.axis not in ("", "timing.duration") else "",
                    f"{p.cycle_time_s:.2f}",
                    f"{p.spent_J:.1f}",
                    f"{slope[p.case]:+.1f}" if p.case in slope else "",
                    where,
                    f"{costs[p.case]:.1f}" if p.case in costs else "",
                    _why(p) if not p.usable else p.status,
                    p.case,
                ]
            )
    return rows


def pair_rows(pairs: list[Pair]) -> list[list[str]]:
    """C against D with finish = "duration" at the same cycle time."""
    rows = []
    for p in pairs:
        where = ", ".join(f"{k} = {v}" for k, v in p.values.items())
        flags = [
            f"{m} {x.status}" + (" (limits exceeded)" if x.violations else "") for m, x in (("C", p.c), ("D", p.d))
        ]
        rows.append(
            [
                where,
                f"{p.c.cycle_time_s:.2f}",
                f"{p.c.spent_J:.1f}",
                f"{p.d.cycle_time_s:.2f}",
                f"{p.d.spent_J:.1f}",
                f"{-100 * p.saving:+.1f} %",
                "; ".join(flags),
            ]
        )
    return rows


PAIR_COLUMNS = ("variant", "C: cycle time [s]", "C: spent [J]", "D: cycle time [s]", "D: spent [J]", "D - C", "status")
FRONT_COLUMNS = (
    "series",
    "value",
    "cycle time [s]",
    "spent E - dV [J]",
    "dE/dT to the next [J/s]",
    "",
    "marginal cost [J/s]",
    "status",
    "case",
)


def write_sweep_report(
    series: list[Series],
    pairs: list[Pair],
    rows: list[dict[str, str]],
    folder: Path,
    source: str,
    sweep_text: str,
) -> Path:
    """``report.html`` in the sweep's folder: the figure embedded, the front and every case."""
    esc = html.escape
    columns = list(rows[0]) if rows else []
    same_time = ""
    if pairs:
        same_time = (
            '<h2>At the same cycle time: C and D with finish = "duration"</h2>'
            + html_table(PAIR_COLUMNS, pair_rows(pairs))
            + "<p>C follows the timing law over the duration; D must be done by it, its timing law "
            "free, with the least energy spent. The law's motion is a feasible point of D's problem, "
            "so D should spend no more than C: <b>D &minus; C</b> is D's energy spent against C's.</p>"
        )
    text = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>poseopt sweep: {esc(source)}</title>
{STYLE}</head><body>
<h1>poseopt sweep: {esc(Path(source).name)}</h1>
<p>{len(rows)} cases of {esc(source)}; every case's result files are in <code>cases/</code>, one row
each in <code>sweep.csv</code>.</p>
<h2>Energy against cycle time</h2>
{embedded_figure(folder / "energy_cycle_time.png")}
<h2>Every series and its front</h2>
{html_table(FRONT_COLUMNS, front_rows(series))}
<p>A series is one method with the same values of every axis but the one that sets the cycle
time. <b>dE/dT</b>: the change of energy spent (E &minus; dV) per second of cycle time to the next
point of the series that finished within every limit (positive: the longer cycle costs more, the
holding power over the extra time outweighing the slower motion). The <b>front</b>: the points
no other point of the series beats in both cycle time and energy; a series whose energy only
grows with the cycle time has its fastest usable point as its whole front. <b>Marginal
cost</b>: the energy one more second of cycle time saves, from a front point to the next slower
one, which is what a second cut from the cycle costs there. <b>Knee</b>: the front point
farthest below the straight line from its fastest to its slowest point, both axes scaled to
[0, 1]: beyond it, more cycle time buys little.</p>
{same_time}
<h2>Every case</h2>
{html_table(columns, [list(r.values()) for r in rows])}
<h2>Sweep file</h2>
<pre>{esc(sweep_text)}</pre>
<h2>Versions</h2>
{versions_table()}
</body></html>
"""
    target = folder / "report.html"
    write_atomic(target, text)
    return target


__all__ = ["fig_energy_cycle_time", "front_rows", "pair_rows", "write_sweep_report"]
