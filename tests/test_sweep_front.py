"""The energy-cycle-time front: Pareto points, the marginal cost against an exact secant, the knee,
and points that do not count (a failed run, a limit exceeded)."""

from __future__ import annotations

import csv
import json

import pytest

from poseopt.sweep.front import Point, knee, pareto, read_summaries, same_cycle_time, series_of


def _p(t, e, status="ok", violations=0, case=""):
    return Point(case or f"{t:g}", t, e, status, violations, "")


def test_the_front_is_the_points_no_other_beats_in_both():
    points = [_p(10, 500), _p(12, 520), _p(14, 300), _p(20, 310), _p(25, 200), _p(11, 100, status="failed")]
    points.append(_p(13, 50, violations=1))  # faster and cheaper, but a limit exceeded: not on the front
    points.append(Point("short", 30, 10, "degraded", 0, "", done=False))  # D stopped short of the end
    front = pareto(points)
    assert [(p.cycle_time_s, p.spent_J) for p in front] == [(10, 500), (14, 300), (25, 200)]
    for p in points:  # every usable point is on the front or beaten by one of it in both
        if p.usable and p not in front:
            assert any(f.cycle_time_s <= p.cycle_time_s and f.spent_J <= p.spent_J for f in front)


def test_the_marginal_cost_is_the_secant_of_the_front():
    """E(T) = a + b / T: between T1 and T2 one more second saves b / (T1 T2) joules per second."""
    from poseopt.sweep.front import Series

    a, b = 200.0, 6000.0
    times = [20.0, 25.0, 30.0, 40.0, 60.0]
    points = [_p(t, a + b / t) for t in times]
    front = pareto(points)
    series = Series("mppo", {}, "timing.duration", points, front, knee(front))
    assert series.marginal_cost() == pytest.approx([b / (t1 * t2) for t1, t2 in zip(times, times[1:])], rel=1e-12)
    assert all(c > 0 for c in series.marginal_cost())


def test_the_knee_is_where_more_time_stops_paying():
    """A front that falls steeply to 30 s and is flat after it: the knee is at 30 s."""
    front = pareto([_p(20, 1000), _p(25, 600), _p(30, 320), _p(40, 300), _p(60, 290)])
    assert knee(front).cycle_time_s == 30
    assert knee(front[:2]) is None  # two points: no knee
    line = [_p(20 + 3.7 * i, 300 - 11.3 * i + 1e-9 * (-1) ** i) for i in range(6)]
    assert knee(pareto(line)) is None  # a straight line (rounded either way) has none


def test_series_split_by_method_and_by_every_axis_but_the_cycle_time(tmp_path):
    axes = ["timing.duration", "methods.smppo.finish", "methods.smppo.feed_weight"]
    rows = []
    for i, (method, duration, finish, weight, energy) in enumerate(
        [
            ("mppo", "20.0", "", "", 900.0),
            ("mppo", "30.0", "", "", 700.0),
            ("smppo", "20.0", "duration", "", 800.0),
            ("smppo", "30.0", "duration", "", 600.0),
            ("smppo", "", "", "100.0", 500.0),
            ("smppo", "", "", "400.0", 650.0),
        ]
    ):
        folder = tmp_path / "cases" / f"{i:03d}"
        folder.mkdir(parents=True)
        summary = {"limit_violations": {}, **({"finish": finish or "free"} if method == "smppo" else {})}
        (folder / "summary.json").write_text(json.dumps(summary))
        t = duration or ("35.0" if weight == "100.0" else "22.0")
        rows.append(
            {
                "case": f"{i:03d}",
                "method": method,
                "timing.duration": duration,
                "methods.smppo.finish": finish,
                "methods.smppo.feed_weight": weight,
                "energy_J": repr(energy + 10.0),
                "energy_potential_change_J": "10.0",
                "duration_s": t,
                "status": "ok",
                "folder": f"cases/{i:03d}",
            }
        )
    with open(tmp_path / "sweep.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    series = {(s.method, tuple(s.fixed.items())): s for s in series_of(rows, axes, read_summaries(rows, tmp_path))}
    assert set(series) == {("mppo", ()), ("smppo", (("methods.smppo.finish", "duration"),)), ("smppo", ())}
    free = series[("smppo", ())]
    assert free.axis == "methods.smppo.feed_weight" and [p.value for p in free.points] == ["400.0", "100.0"]
    assert [p.spent_J for p in series[("mppo", ())].front] == [900.0, 700.0]  # E - dV
    assert series[("smppo", (("methods.smppo.finish", "duration"),))].axis == "timing.duration"
    pairs = same_cycle_time(rows, axes, read_summaries(rows, tmp_path))  # C against D done by the same duration only
    assert [(p.values, p.c.spent_J, p.d.spent_J) for p in pairs] == [
        ({"timing.duration": "20.0"}, 900.0, 800.0),
        ({"timing.duration": "30.0"}, 700.0, 600.0),
    ]
    assert pairs[1].saving == pytest.approx(100.0 / 700.0, rel=1e-12)


def test_groups_add_cases_and_a_method_is_not_multiplied_by_another_methods_settings(tmp_path):
    from poseopt.sweep.spec import read_sweep

    (tmp_path / "sweep.toml").write_text(
        'scenario = "paper"\nmethods = ["mppo", "smppo"]\n[axes]\n"timing.duration" = [30.0, 45.0]\n'
        '"methods.smppo.finish" = ["duration", "free"]\n'
        '[[group]]\nmethods = ["smppo", "mppo"]\naxes = { "methods.smppo.feed_weight" = [100.0, 400.0] }\n'
        '[[group]]\nmethods = ["mppo-3joint"]\naxes = { "methods.mppo.horizon" = [20, 40] }\n'
    )
    cases = read_sweep(tmp_path / "sweep.toml").cases()
    got = [(c.method, tuple(sorted(c.values.items()))) for c in cases]
    duration = "timing.duration"
    assert got[:6] == [  # C once per duration (the finish axis is D's); D per duration and finish
        ("mppo", ((duration, 30.0),)),
        ("smppo", (("methods.smppo.finish", "duration"), (duration, 30.0))),
        ("smppo", (("methods.smppo.finish", "free"), (duration, 30.0))),
        ("mppo", ((duration, 45.0),)),
        ("smppo", (("methods.smppo.finish", "duration"), (duration, 45.0))),
        ("smppo", (("methods.smppo.finish", "free"), (duration, 45.0))),
    ]
    assert got[6:] == [  # the second group's C is the base scenario's once; mppo-3joint reads mppo's table
        ("smppo", (("methods.smppo.feed_weight", 100.0),)),
        ("mppo", ()),
        ("smppo", (("methods.smppo.feed_weight", 400.0),)),
        ("mppo-3joint", (("methods.mppo.horizon", 20),)),
        ("mppo-3joint", (("methods.mppo.horizon", 40),)),
    ]
    assert len({c.name for c in cases}) == len(cases) and cases[7].data == {"name": cases[7].name, "base": "paper"}


@pytest.mark.parametrize(
    "text,words",
    [
        ('[[group]]\nmethods = ["ik"]\naxis = {}\n', "group[0].axis: unknown key (allowed: methods, axes)"),
        ('[[group]]\nmethods = ["ik"]\n', "group[0].axes: missing"),
        ('[[group]]\nmethods = ["slow"]\naxes = {}\n', "group[0].methods: must be a non-empty list"),
        ('[[group]]\naxes = { "timing.duration" = [] }\n', 'group[0].axes."timing.duration": must be a non-empty list'),
    ],
    ids=["unknown key", "no axes", "unknown method", "empty axis"],
)
def test_a_bad_group_is_one_line(tmp_path, text, words):
    from poseopt.errors import ScenarioError
    from poseopt.sweep.spec import read_sweep

    (tmp_path / "sweep.toml").write_text('scenario = "paper"\nmethods = ["ik"]\n' + text)
    with pytest.raises(ScenarioError) as err:
        read_sweep(tmp_path / "sweep.toml")
    assert words in str(err.value) and "\n" not in str(err.value)
