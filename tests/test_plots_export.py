"""The plan out of the program: the JSON summary, the time-stamped CSV, the V+ program, and the
figures, for a feasible plan (the default scenario, planned once per module) and infeasible
ones."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from peginsert.errors import ParameterError
from peginsert.export import CSV_COLUMNS, chosen_of_plan, plan_to_dict, vplus_text, write_plan_csv, write_plan_json
from peginsert.geometry import Misalignment
from peginsert.planner import Plan, plan_insertion
from peginsert.scenario import Scenario

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def plan(planned: Callable[..., Plan]) -> Plan:
    """The default scenario's plan."""
    p = planned(Scenario.default())
    assert p.ok and p.segments is not None and p.baseline is not None
    return p


@pytest.fixture(scope="module")
def over_limit() -> Plan:
    """Infeasible: the quasi-static floor force exceeds a 10 N limit."""
    return plan_insertion(Scenario.default().replace(force_limit=10.0))


@pytest.fixture(scope="module")
def not_captured() -> Plan:
    """Infeasible: the peg misses the hole's opening."""
    return plan_insertion(Scenario.default().replace(misalignment=Misalignment(-0.0012, -0.0001, 0.0017)))


def _walk(value: Any, where: str = "") -> None:
    """Only plain JSON types, and no NaN or infinity, anywhere."""
    if isinstance(value, dict):
        for k, v in value.items():
            assert isinstance(k, str), where
            _walk(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _walk(v, f"{where}[{i}]")
    else:
        assert value is None or type(value) in (str, bool, int, float), (where, type(value))
        if type(value) is float:
            assert math.isfinite(value), where


# -- JSON --------------------------------------------------------------------------------------


def test_json_has_the_required_keys_and_types(plan: Plan) -> None:
    d = plan_to_dict(plan)
    _walk(d)
    assert d["capture"]["captured"] is True
    assert d["force_limit_n"] == 100.0
    assert d["force_limit_kind"] == "resultant"
    assert d["ok"] is True and d["reason"] is None
    assert d["verdict"] == plan.verdict
    assert plan.varying is not None and plan.baseline is not None and plan.segments is not None
    assert d["plan"]["cycle_time_s"] == pytest.approx(plan.varying.cycle_time_s)
    assert d["plan"]["peak_force_n"] == pytest.approx(plan.varying.peak_force_n)
    assert d["plan"]["peak_force_n"] <= d["force_limit_n"]
    assert d["plan"]["safe"] is True
    assert set(d["plan"]["peak_by_phase_n"]) == set(plan.varying.profile.phase_names)
    base = d["baseline"]
    assert base["cycle_time_s"] == pytest.approx(plan.baseline.cycle_time_s)
    assert base["peak_force_n"] == pytest.approx(plan.baseline.peak_force_n)
    # The baseline's speed is the constant speed it cruises at.
    v = float(np.max(plan.baseline.profile.knots[:, 2]))
    assert base["speed_mps"] == pytest.approx(v)
    assert base["speed_percent"] == pytest.approx(100 * v / plan.scenario.robot.quill_full_speed)
    assert d["speedup"] == pytest.approx(plan.speedup)
    assert d["speedup"] == pytest.approx(base["cycle_time_s"] / d["plan"]["cycle_time_s"])
    assert d["segments_plan"]["cycle_time_s"] == pytest.approx(plan.segments.cycle_time_s)
    for key in ("margin_m", "L_exact_m", "L_paper_m"):
        assert isinstance(d["capture"][key], float)
    feas = d["feasibility"]
    assert feas["feasible"] is True and feas["reason"] is None
    assert feas["floor_force_n"] == pytest.approx(plan.feasibility.floor_force_n)
    assert set(feas["floor_forces_n"]) == {"resultant", "axial", "lateral", "normal"}
    assert set(feas["correction"]) == {"dx_m", "dy_m", "dyaw_rad"}
    sc = d["scenario"]
    assert sc["robot"] == plan.scenario.robot.name
    assert sc["peg_width_m"] == 0.020 and sc["hole_width_m"] == 0.02005
    assert sc["clearance_m"] == pytest.approx(25e-6)
    assert sc["misalignment"]["dx_m"] == -0.0003 and sc["friction"] == 0.1


def test_json_segments(plan: Plan) -> None:
    d = plan_to_dict(plan)
    assert plan.varying is not None
    segs = d["plan"]["segments"]
    assert [s["phase"] for s in segs] == [g.phase for g in plan.varying.segments]
    keys = {"phase", "start_s", "end_s", "depth_from_m", "depth_to_m", "speed_mps", "speed_percent", "peak_force_n"}
    for s, g in zip(segs, plan.varying.segments):
        assert keys <= set(s)
        assert s["start_s"] <= s["end_s"]
        assert s["speed_percent"] == pytest.approx(g.speed_percent)
        # The mean speed never exceeds the largest commanded one.
        assert s["speed_mps"] <= s["max_speed_mps"] + 1e-12
    assert segs[0]["depth_from_m"] == pytest.approx(-plan.scenario.start_height)
    assert segs[-1]["depth_to_m"] == pytest.approx(plan.scenario.insertion_depth)
    assert [s["phase"] for s in d["segments_plan"]["segments"]][:4] == ["approach", "touch", "chamfer", "bore"]


def test_json_round_trips(plan: Plan, tmp_path: Path) -> None:
    d = plan_to_dict(plan)
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text) == d
    path = tmp_path / "plan.json"
    write_plan_json(plan, path)
    assert json.loads(path.read_text(encoding="utf-8")) == d


@pytest.mark.parametrize("which", ["over_limit", "not_captured"])
def test_json_of_an_infeasible_plan(which: str, request: pytest.FixtureRequest, tmp_path: Path) -> None:
    p: Plan = request.getfixturevalue(which)
    d = plan_to_dict(p)
    _walk(d)
    assert d["plan"] is None and d["baseline"] is None and d["segments_plan"] is None
    assert d["ok"] is False and d["speedup"] is None
    assert d["feasibility"]["feasible"] is False
    assert isinstance(d["reason"], str) and d["reason"] == d["feasibility"]["reason"]
    assert d["verdict"].startswith("INFEASIBLE")
    if which == "not_captured":
        assert d["capture"]["captured"] is False and d["capture"]["margin_m"] < 0
        assert "not captured" in d["reason"]
    else:
        assert d["capture"]["captured"] is True
        assert d["feasibility"]["floor_force_n"] > d["force_limit_n"] == 10.0
    write_plan_json(p, tmp_path / "p.json")
    assert json.loads((tmp_path / "p.json").read_text(encoding="utf-8")) == d


def test_json_of_a_feasible_plan_without_a_safe_motion(plan: Plan) -> None:
    p = dataclasses.replace(plan, varying=None, segments=None, baseline=None)
    d = plan_to_dict(p)
    _walk(d)
    assert d["plan"] is None and d["ok"] is False
    assert d["feasibility"]["feasible"] is True
    assert d["reason"] == p.verdict and d["reason"].startswith("NO SAFE PLAN")


# -- CSV ---------------------------------------------------------------------------------------


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        assert reader.fieldnames is not None
        return list(reader.fieldnames), rows


def test_csv_columns_times_and_command(plan: Plan, tmp_path: Path) -> None:
    path = tmp_path / "plan.csv"
    write_plan_csv(plan, path)
    header, rows = _read_csv(path)
    assert tuple(header) == CSV_COLUMNS
    assert plan.varying is not None
    m = plan.varying
    t = np.array([float(r["t_s"]) for r in rows])
    assert t[0] == 0.0
    assert np.all(np.diff(t) > 0)
    assert t[-1] == pytest.approx(m.cycle_time_s, abs=1e-9)
    # At least every millisecond, and every knot of the command.
    assert np.max(np.diff(t)) <= 1e-3 + 1e-9
    knots = m.profile.knots[:, 0]
    assert np.all(np.min(np.abs(t[None, :] - knots[:, None]), axis=1) < 1e-9)
    z, v = m.profile.sample(t)
    assert np.allclose([float(r["depth_cmd_m"]) for r in rows], z, rtol=0, atol=1e-9)
    assert np.allclose([float(r["speed_cmd_mps"]) for r in rows], v, rtol=1e-8, atol=1e-9)
    full = plan.scenario.robot.quill_full_speed
    assert np.allclose([float(r["speed_percent"]) for r in rows], 100 * v / full, rtol=1e-8, atol=1e-7)
    assert [r["phase"] for r in rows] == [m.profile.phase_at(float(x)) for x in t]
    assert rows[0]["phase"] == "approach" and {"touch", "chamfer", "bore"} <= {r["phase"] for r in rows}


def test_csv_verification_columns(plan: Plan, tmp_path: Path) -> None:
    path = tmp_path / "plan.csv"
    write_plan_csv(plan, path)
    _, rows = _read_csv(path)
    assert plan.varying is not None
    m = plan.varying
    t = np.array([float(r["t_s"]) for r in rows])
    measured = CSV_COLUMNS[5:-1]
    assert CSV_COLUMNS[-1] == "event" and all(r["event"] == "" for r in rows)  # an unguarded plan has no events
    inside = t >= m.window_start - 1e-12
    for r, ins in zip(rows, inside):
        filled = [r[k] != "" for k in measured]
        assert all(filled) if ins else not any(filled)
    ver = m.verification
    rows_in = [r for r, ins in zip(rows, inside) if ins]
    t_in = t[inside]
    # Interpolated from the verification's samples.
    t_ver = ver.t + m.window_start
    fz = np.array([float(r["force_z_n"]) for r in rows_in])
    assert np.allclose(fz, np.interp(t_in, t_ver, ver.force_hand[:, 2]), atol=1e-6)
    depth = np.array([float(r["depth_m"]) for r in rows_in])
    assert np.allclose(depth, np.interp(t_in, t_ver, ver.depth), atol=1e-12)
    f = np.array([[float(r[k]) for k in ("force_x_n", "force_y_n", "force_z_n")] for r in rows_in])
    res = np.array([float(r["force_resultant_n"]) for r in rows_in])
    assert np.all(res >= np.linalg.norm(f, axis=1) - 1e-6)  # interpolated norms bound the norm of interpolants
    assert res.max() <= m.peak_force_n + 1e-6  # samples never exceed the verified peak
    assert depth[-1] == pytest.approx(plan.scenario.insertion_depth, abs=1e-4)


def test_csv_of_other_motions_and_errors(plan: Plan, over_limit: Plan, tmp_path: Path) -> None:
    path = tmp_path / "base.csv"
    write_plan_csv(plan, path, motion="baseline", step=0.01)
    _, rows = _read_csv(path)
    assert plan.baseline is not None
    assert float(rows[-1]["t_s"]) == pytest.approx(plan.baseline.cycle_time_s, abs=1e-9)
    with pytest.raises(ParameterError) as e:
        write_plan_csv(over_limit, tmp_path / "x.csv")
    assert e.value.field == "motion"
    with pytest.raises(ParameterError):
        write_plan_csv(plan, tmp_path / "x.csv", motion="fastest")
    with pytest.raises(ParameterError):
        write_plan_csv(plan, tmp_path / "x.csv", step=0.0)


# -- V+ ----------------------------------------------------------------------------------------

_SPEED = re.compile(r"^\s*SPEED\s+([0-9.]+)( MMPS)?\s*$")
_MOVES = re.compile(r"^\s*MOVES\s+SHIFT\((hole\.approach|touch\.loc) BY 0, 0, -([0-9.]+)\)\s*$")


def _program_lines(text: str) -> list[str]:
    """The instruction lines: comments and blank lines removed."""
    return [ln.split(";", 1)[0].rstrip() for ln in text.splitlines() if ln.split(";", 1)[0].strip()]


def test_vplus_program_structure(plan: Plan) -> None:
    pf = chosen_of_plan(plan, "segments").plan_file
    text = vplus_text(pf, name="ins.one")
    lines = text.splitlines()
    assert lines[0] == ".PROGRAM ins.one()" and lines[-1] == ".END"
    code = _program_lines(text)[1:-1]
    assert code[:3] == ["    ACCEL 100, 100", "    MOVE hole.approach", "    BREAK"]
    # Each move: its one-motion SPEED, its MOVES; a BREAK where the plan stops.
    body = code[3:]
    moves = pf.program.moves
    k = 0
    for m in moves:
        assert _SPEED.match(body[k]) and _MOVES.match(body[k + 1]), body[k : k + 2]
        k += 2
        if m.stop:
            assert body[k].strip() == "BREAK"
            k += 1
    assert k == len(body) and "ALWAYS" not in "\n".join(code)
    assert "LOCATION hole.approach: the peg tip" in text and "V+ Language Reference Guide" in text


def test_vplus_speeds_and_distances_are_the_verified_motions(plan: Plan) -> None:
    pf = chosen_of_plan(plan, "segments").plan_file
    s = plan.scenario
    code = _program_lines(vplus_text(pf))
    speeds = [m for ln in code if (m := _SPEED.match(ln))]
    shifts = [float(m.group(2)) for ln in code if (m := _MOVES.match(ln))]
    full = s.robot.quill_full_speed
    written = [float(m.group(1)) / 1e3 if m.group(2) else float(m.group(1)) / 100 * full for m in speeds]
    assert written == [m.speed for m in pf.program.moves]
    assert shifts == [pytest.approx(1e3 * m.to, abs=5e-7) for m in pf.program.moves]
    # The segments' verified cruise speeds are the written ones (rounded down, 4 figures).
    assert plan.segments is not None
    seg = {g.phase: g for g in plan.segments.segments}
    assert written[0] == full and seg["bore"].max_speed == pytest.approx(written[-1], rel=1e-12)
    assert seg["chamfer"].max_speed == pytest.approx(written[2], rel=1e-12)
    # The distances are from the start location; the last is the whole travel; the first stops
    # at the stand-off, before the hole.
    assert shifts[-1] == pytest.approx(1e3 * (s.start_height + s.insertion_depth), abs=1e-6)
    assert shifts[0] == pytest.approx(1e3 * (s.start_height - s.standoff), abs=1e-6)
    assert np.all(np.diff(shifts) > 0)


def test_vplus_errors(plan: Plan, over_limit: Plan) -> None:
    with pytest.raises(ParameterError) as e:
        chosen_of_plan(over_limit)
    assert e.value.field == "--form"
    pf = chosen_of_plan(plan).plan_file
    for bad in ("1peg", "peg insert", "a_very_long_program_name"):
        with pytest.raises(ParameterError):
            vplus_text(pf, name=bad)


# -- plots -------------------------------------------------------------------------------------


def _assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE


def _line(ax: Any, label: str) -> Any:
    """The one line of ``ax`` labelled ``label``."""
    lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(lines) == 1, (label, [ln.get_label() for ln in ax.get_lines()])
    return lines[0]


def _assert_line(ax: Any, label: str, x: Any, y: Any) -> None:
    line = _line(ax, label)
    np.testing.assert_array_equal(np.asarray(line.get_xdata(), dtype=float), np.asarray(x, dtype=float))
    np.testing.assert_array_equal(np.asarray(line.get_ydata(), dtype=float), np.asarray(y, dtype=float))


def _assert_response_panel(ax: Any, twin: Any, t: Any, v: Any) -> None:
    """x and y (mm) on ``ax``, yaw (mrad) on its twin, the samples of ``(t, v)``."""
    ok = np.isfinite(v).all(axis=1)
    _assert_line(ax, "x", t[ok], 1e3 * v[ok, 0])
    _assert_line(ax, "y", t[ok], 1e3 * v[ok, 1])
    _assert_line(twin, "yaw", t[ok], 1e3 * v[ok, 2])


def _text(fig: Any) -> str:
    return "\n".join(t.get_text() for ax in fig.axes for t in ax.texts)


def test_plot_plan_feasible(plan: Plan, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from peginsert.plots import plot_plan

    path = tmp_path / "plan.png"
    fig = plot_plan(plan, path)
    _assert_png(path)
    assert plan.response is not None and plan.crossing is not None and plan.varying is not None
    s = plan.scenario
    # The top row (deflection and its yaw twin, the crossing), then per motion force, depth and
    # the depth's speed twin.
    assert len(fig.axes) == 3 + 3 * 3
    deflection, yaw, crossing = fig.axes[:3]
    assert deflection.get_title().startswith("step response to (Fx, Fy, tau_z) = ")
    assert (deflection.get_xlabel(), deflection.get_ylabel(), yaw.get_ylabel()) == (
        "time since the step (s)",
        "deflection x, y (mm)",
        "yaw (mrad)",
    )
    _assert_response_panel(deflection, yaw, plan.response.t, plan.response.deflection)
    assert crossing.get_title() == "chamfer crossing: planned tip depth from the response"
    assert crossing.get_ylabel() == "tip depth (mm)"
    _assert_line(crossing, "z_plan(t): crossing profile", plan.crossing[0], 1e3 * plan.crossing[1])
    motions = [
        ("varying-speed plan", plan.varying),
        ("constant-speed segments", plan.segments),
        ("baseline (constant speed)", plan.baseline),
    ]
    for i, (label, m) in enumerate(motions):
        assert m is not None
        force, depth, speed = fig.axes[3 + 3 * i : 6 + 3 * i]
        assert force.get_title().startswith(
            f"{label}: {m.cycle_time_s:.3f} s, verified peak resultant {m.peak_force_n:.4g} N, safe"
        )
        assert (force.get_xlabel(), force.get_ylabel()) == ("time since first contact (s)", "contact force (N)")
        t = m.verification.t + m.window_start - (m.window_start + m.verification.first_contact)
        _assert_line(force, "resultant |F|", t, np.linalg.norm(m.verification.force_hand, axis=1))
        _assert_line(force, "axial |Fz|", t, np.abs(m.verification.force_hand[:, 2]))
        assert _line(force, f"limit {s.force_limit:g} N (resultant)").get_ydata()[0] == s.force_limit
        assert (
            depth.get_title()
            == f"depth and speed: final depth {m.final_depth * 1e3:.3f} mm (target {s.insertion_depth * 1e3:g} mm)"
        )
        _assert_line(depth, "actual tip depth", t, 1e3 * m.verification.depth)
        _assert_line(depth, "commanded depth", t, 1e3 * m.verification.depth_cmd)
        # The command's speed on a linear axis: exactly the profile's, stops drawn as zero.
        assert speed.get_ylabel() == "commanded speed (mm/s)" and speed.get_yscale() == "linear"
        line = _line(speed, "commanded speed")
        tt, mmps = (np.asarray(a, dtype=float) for a in line.get_data())
        t_contact = m.window_start + m.verification.first_contact
        np.testing.assert_allclose(mmps, 1e3 * m.profile.sample(tt + t_contact)[1], rtol=1e-12, atol=1e-12)
        assert np.all(np.isfinite(mmps)) and mmps.min() >= 0.0
        assert mmps.max() <= 1e3 * s.robot.quill_full_speed * (1 + 1e-12) and speed.get_ylim()[0] == 0.0
        if label == "varying-speed plan":
            assert (mmps == 0.0).any()  # its crossing is stop-and-go: the stops are on the axis

        # The phases: one shade each over the force and the depth panels (each over its own
        # time range), named in the force panel's own legend, in order (none clipped: no text is
        # written at a phase).
        def shown(ax: Any, m: Any = m, t_contact: float = t_contact) -> list[str]:
            lo, hi = ax.get_xlim()
            spans = m.profile.phase_spans(m.cycle_time_s)
            return [name for name, a, b in spans if min(b - t_contact, hi) > max(a - t_contact, lo)]

        legends = [c for c in force.get_children() if type(c).__name__ == "Legend"]
        names = [[t.get_text() for t in lg.get_texts()] for lg in legends]
        assert shown(force) in names and len(shown(force)) >= 2, names
        assert not force.texts
        assert [p.get_label() for p in depth.patches] == [f"_{n}" for n in shown(depth)]
        assert force.get_xlim()[0] >= -0.05 - 1e-12  # from shortly before the first contact
    title = fig._suptitle.get_text()
    assert f"varying-speed plan {plan.varying.cycle_time_s:.3f} s" in title
    assert f"speedup {plan.speedup:.1f}x" in title and "NOT SAFE" not in title


@pytest.mark.parametrize("which", ["over_limit", "not_captured"])
def test_plot_plan_infeasible(which: str, request: pytest.FixtureRequest, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from peginsert.plots import plot_plan

    p: Plan = request.getfixturevalue(which)
    path = tmp_path / "infeasible.png"
    fig = plot_plan(p, str(path))
    _assert_png(path)
    # No response, no motion: one text panel saying why, with the numbers.
    assert len(fig.axes) == 1 and not fig.axes[0].axison
    text = _text(fig)
    assert " ".join(p.verdict.split()[:6]) in " ".join(text.split())
    assert f"capture: {'yes' if bool(p.feasibility.capture.captured) else 'NO'}" in text
    assert f"limit: {p.scenario.force_limit:g} N ({p.scenario.force_limit_kind})" in text
    assert fig._suptitle.get_text().endswith("INFEASIBLE")


def test_plot_plan_partial(plan: Plan, tmp_path: Path) -> None:
    """A response and a crossing profile but no motion: the top row and the reasons."""
    pytest.importorskip("matplotlib")
    from peginsert.plots import plot_plan

    path = tmp_path / "partial.png"
    partial = dataclasses.replace(plan, varying=None, segments=None, baseline=None)
    fig = plot_plan(partial, path)
    _assert_png(path)
    assert plan.response is not None and plan.crossing is not None
    assert len(fig.axes) == 4
    deflection, yaw, crossing, reasons = fig.axes
    _assert_response_panel(deflection, yaw, plan.response.t, plan.response.deflection)
    _assert_line(crossing, "z_plan(t): crossing profile", plan.crossing[0], 1e3 * plan.crossing[1])
    # Without a varying plan, no command is drawn over the profile.
    assert [ln.get_label() for ln in crossing.get_lines() if not ln.get_label().startswith("_")] == [
        "z_plan(t): crossing profile"
    ]
    assert not reasons.axison and " ".join(partial.verdict.split()[:6]) in " ".join(_text(fig).split())
    assert fig._suptitle.get_text().endswith("NO SAFE PLAN")


def test_plot_response(plan: Plan, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from peginsert.plots import plot_response

    r = plan.response
    assert r is not None and plan.step_wrench is not None
    path = tmp_path / "response.png"
    fig = plot_response(r, path, wrench=plan.step_wrench, q0=plan.scenario.q0)
    _assert_png(path)
    assert len(fig.axes) == 4
    top, bottom, top_twin, bottom_twin = fig.axes
    _assert_response_panel(top, top_twin, r.t, r.deflection)
    assert (top.get_ylabel(), top_twin.get_ylabel()) == ("deflection x, y (mm)", "yaw (mrad)")
    ok = np.isfinite(r.deflection_rate).all(axis=1)
    _assert_line(bottom, "dx/dt", r.t[ok], 1e3 * r.deflection_rate[ok, 0])
    _assert_line(bottom, "dy/dt", r.t[ok], 1e3 * r.deflection_rate[ok, 1])
    _assert_line(bottom_twin, "dyaw/dt", r.t[ok], 1e3 * r.deflection_rate[ok, 2])
    assert (bottom.get_xlabel(), bottom.get_ylabel()) == ("time since the step (s)", "rate x, y (mm/s)")
    title = fig._suptitle.get_text()
    assert title.startswith(f"step response to (Fx, Fy, tau_z) = ({plan.step_wrench[0]:.1f} N, ")
    assert "run ended" not in title
    pose = ", ".join(f"{np.degrees(a):.1f}" for a in plan.scenario.q0)
    assert f"in the hand frame at theta = ({pose}) deg" in title.splitlines()[0]
    # A title given is the title drawn.
    assert plot_response(r, tmp_path / "r.png", title="mine")._suptitle.get_text() == "mine"


def test_plots_leave_pyplot_alone(plan: Plan, tmp_path: Path) -> None:
    mpl = pytest.importorskip("matplotlib")
    from peginsert.plots import plot_plan

    backend = mpl.get_backend()
    plot_plan(plan, tmp_path / "p.png")
    assert mpl.get_backend() == backend
    import sys

    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_plot_bad_suffix(plan: Plan, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from peginsert.plots import plot_plan

    with pytest.raises(ParameterError) as e:
        plot_plan(plan, tmp_path / "plan.docx")
    assert e.value.field == "path"


def test_plot_without_matplotlib_says_how_to_get_it(
    plan: Plan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from peginsert.plots import plot_plan

    # A None entry in sys.modules makes the import fail, as if matplotlib were not installed.
    monkeypatch.setitem(__import__("sys").modules, "matplotlib.backends.backend_agg", None)
    with pytest.raises(ImportError, match=r"pip install 'peginsert\[plot\]'"):
        plot_plan(plan, tmp_path / "p.png")
    assert not (tmp_path / "p.png").exists()
