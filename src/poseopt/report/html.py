"""One self-contained HTML report of a comparison: the table, every figure, the scenario, versions."""

from __future__ import annotations

import base64
import html
import json
import platform
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from poseopt import __version__
from poseopt.report.files import write_atomic
from poseopt.report.tables import COLUMNS, comparison_rows, paper_applies

if TYPE_CHECKING:
    from poseopt.api import Result

FIGURES = {  # file stem -> caption, in the paper's order
    "path_feed": "The path: its blends, the programmed corners and G0 moves, and the feed along it",
    "fig3_poses": "Fig. 3: the robot at several instants, A and B (3-joint robot)",
    "fig4_states": "Fig. 4: joint states and gravitational load w(q), A and B",
    "fig6_paths": "Fig. 6: TCP and flange paths of C: the arm rounds the corners, the hexapod follows them",
    "fig7_errors": "Fig. 7: tracking error between the collocation points",
    "fig8_states_energy": "Fig. 8: joint states and cumulative energy E(t), B and C",
    "fig9_paths_smppo": "Fig. 9: TCP and flange paths of D, markers equidistant in time",
    "fig10_timing_law": "Fig. 10: D's timing law s(t) and feed against the reference",
    "fig11_energy": "Fig. 11: energy E(t) of every method",
    "fig12_energy_mech": "Fig. 12: the mechanical part of the energy only",
}
PACKAGES = ("casadi", "numpy", "scipy", "matplotlib", "tqdm")


def versions() -> dict[str, str]:
    out = {"poseopt": __version__, "python": platform.python_version(), "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:  # pragma: no cover
            out[name] = "not installed"
    return out


STYLE = """<style>
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; font-size: 0.85em; }
td, th { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: right; white-space: nowrap; }
.wide { overflow-x: auto; }
td:first-child, th:first-child { text-align: left; }
figure { margin: 1.5em 0; } img { max-width: 100%; }
figcaption { font-size: 0.9em; color: #555; }
pre { background: #f5f5f5; padding: 0.8em; overflow-x: auto; font-size: 0.8em; }
</style>"""  # every report's page style (compare's and a sweep's)


def html_table(columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A scrolling table of ``rows`` under ``columns``, every cell escaped."""
    esc = html.escape
    head = "".join(f"<th>{esc(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f'<div class="wide"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def embedded_figure(png: Path, caption: str = "") -> str:
    """``png`` as a <figure> with the image embedded (base64), "" where the file is missing."""
    if not png.exists():
        return ""
    data = base64.b64encode(png.read_bytes()).decode()
    below = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
    return f'<figure><img alt="{html.escape(png.stem)}" src="data:image/png;base64,{data}">{below}</figure>'


def versions_table() -> str:
    """The versions of poseopt, Python and the numerical packages, as a table."""
    esc = html.escape
    return (
        "<table>" + "".join(f"<tr><td>{esc(k)}</td><td>{esc(v)}</td></tr>" for k, v in versions().items()) + "</table>"
    )


def write_html_report(
    results: Sequence[Result], summaries: dict[str, dict[str, Any]], folder: Path, notes: Sequence[str] = ()
) -> Path:
    """``report.html`` in ``folder``: the figures found there embedded as PNG, no external file."""
    scenario = results[0].scenario
    paper = paper_applies(scenario)
    esc = html.escape
    figures = [embedded_figure(folder / f"{stem}.png", caption) for stem, caption in FIGURES.items()]
    status = "".join(
        f"<li><b>{esc(m)}</b>: status {esc(str(s.get('status', '-')))}, "
        f"solver {esc(json.dumps(s.get('solver_status', {})))}"
        + (f", fallback at {len(s['fallback_steps'])} steps" if s.get("fallback_steps") else "")
        + "</li>"
        for m, s in summaries.items()
    )
    view = ""
    if scenario.spatial:  # the interactive 3-D view (plotly, its JavaScript inline: works offline)
        from poseopt.report.view_3d import view_3d_html

        view = (
            "<h2>The motion in 3-D</h2><p>Drag to rotate, scroll to zoom, play or scrub the motion; the "
            "dotted lines are the flange paths, the shaded bodies the links' shapes from the robot's URDF "
            f"(click a legend entry to hide it).</p>{view_3d_html(results)}"
        )
    text = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>poseopt: {esc(scenario.name)}</title>
{STYLE}</head><body>
<h1>poseopt comparison: scenario {esc(scenario.name)}</h1>
<p>{esc(scenario.description)} (source {esc(scenario.source)}, digest {esc(scenario.digest)}).</p>
<h2>Energy and accuracy</h2>
{html_table(COLUMNS, comparison_rows(summaries, paper=paper))}
<p><b>spent</b> = E &minus; dV, the energy really spent: what the drives lose, the headline (a
machining cell repeats its task, and potential energy stored at the end is not spent); its share is
of A's. E = the integral of P_w with regeneration, the paper's figure (the quadrature of the
applied torques for the collocation methods), with its share of A's E beside the paper's own share
("paper", Sect. 7: for comparison, not a target); dV = V(end) &minus; V(start); no-regen clips each
drive's power at zero.</p>
<ul>{status}</ul>
{"".join(f"<p>{esc(n)}</p>" for n in notes)}
{view}<h2>Figures</h2>
{"".join(figures)}
<h2>Scenario (merged)</h2>
<pre>{esc(json.dumps(scenario.data, indent=2, sort_keys=True, default=str))}</pre>
<h2>Versions</h2>
{versions_table()}
</body></html>
"""
    target = folder / "report.html"
    write_atomic(target, text)
    return target
