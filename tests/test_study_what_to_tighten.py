"""What to tighten on the real default study (``peginsert study``): the contributors it ranks
first (a regression guard, with the figures), the re-weighted what-if against the same study
simulated with the changed tolerances, the summary leading with the table, and the refusals of
bad what-ifs and of a directory without rows before anything runs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from cli_call import run_cli as _main

from peginsert.study.report import DISPLAY_UNITS, study_report, what_if_lines

# The commands plan each scenario once (the tests are of what they do with the plan).
pytestmark = pytest.mark.usefixtures("plan_once")

WHAT_IF = "peg_chamfer_width.sigma*=0.5"


@pytest.fixture(scope="module")
def default_study(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """The default study (10,000 parts) with its what-if, without the worst case and the robust
    plans (not what is tested here)."""
    out = tmp_path_factory.mktemp("default") / "rows"
    rc, text, err = _main(
        "study", "--json", "--no-worst-case", "--robust", "0", "--no-progress", "--out", out, "--what-if", WHAT_IF
    )
    assert rc == 0, err
    return json.loads(text), out


def _row(d: dict[str, Any], name: str) -> dict[str, Any]:
    return next(q for q in d["contributors"]["quantities"] if q["name"] == name)


def test_the_leading_contributors_of_the_default_study(default_study: tuple[dict[str, Any], Path]) -> None:
    d, _ = default_study
    c = d["contributors"]
    assert c["method"] == "rbd_fast" and c["n"] == 10000 and c["rows_analysed"] == 10000
    # Failure (74 % of the nominal plan's parts fail): the hole's x offset, then the peg's chamfer
    # width, then the hole's y offset.
    assert [q["name"] for q in c["quantities"][:3]] == ["dx", "peg_chamfer_width", "dy"]
    assert _row(d, "dx")["failure_share"] == pytest.approx(0.115, abs=0.01)
    assert _row(d, "peg_chamfer_width")["failure_share"] == pytest.approx(0.045, abs=0.01)
    assert _row(d, "dx")["failure_sign"] == "-"  # dx nearer 0 (the hole's mean is -0.3 mm): fewer failures
    # The peak force (what the scatter plots show): the hole's height and the peg's chamfer width.
    by_force = sorted(c["quantities"], key=lambda q: -q["force_share"])
    assert [q["name"] for q in by_force[:3]] == ["dz", "peg_chamfer_width", "peg_chamfer_angle"]
    assert _row(d, "dz")["force_share"] == pytest.approx(0.292, abs=0.015)
    assert _row(d, "peg_chamfer_width")["force_share"] == pytest.approx(0.289, abs=0.015)
    assert (_row(d, "dz")["force_sign"], _row(d, "peg_chamfer_width")["force_sign"]) == ("-", "+")
    # A wider chamfer fails more parts: its success by decile falls from about 30 % to under 10 %;
    # the x offset's rises from 1 % to about 50 %.
    width = next(r for r in c["regions"] if r["name"] == "peg_chamfer_width")
    assert _row(d, "peg_chamfer_width")["failure_sign"] == "+" and width["success"][0] > width["success"][-1] + 0.15
    x = next(r for r in c["regions"] if r["name"] == "dx")
    assert x["success"][-1] > x["success"][0] + 0.3
    assert all(r["success_range"] is None for r in c["regions"])  # no range of one quantity reaches 99 %


def test_the_reweighted_what_if_agrees_with_the_simulated_one(default_study: tuple[dict[str, Any], Path]) -> None:
    d, _ = default_study
    w = d["what_if"]
    assert w["change"] == WHAT_IF and w["quantities"] == ["peg_chamfer_width"]
    sim, rew = w["changed"], w["reweighted"]
    assert rew["refused"] is None and rew["ess"] == pytest.approx(5000, rel=0.01)
    assert rew["success_ci"][0] <= sim["success_probability"] <= rew["success_ci"][1]
    assert sim["success_ci"][0] <= rew["success_probability"] <= sim["success_ci"][1]
    # The change matters: halving the chamfer width's spread inserts more parts than the study.
    assert sim["success_ci"][0] > w["studied"]["success_ci"][1]
    assert w["studied"]["success_probability"] == d["success_probability"]
    assert sim["config_hash"] != w["studied"]["config_hash"]
    # The contributors table re-weights its leading three the same way: halving the chamfer
    # width's spread there is the what-if's re-weighted estimate.
    width = _row(d, "peg_chamfer_width")["what_if"]
    assert width["success_probability"] == rew["success_probability"] and width["ess"] == rew["ess"]


def test_the_summary_leads_with_the_table_and_analyze_reprints_it(default_study: tuple[dict[str, Any], Path]) -> None:
    d, out = default_study
    lines = study_report(d).splitlines()
    assert lines[1].startswith("  what to tighten") and lines[3].split()[0] == "dx"
    assert any(line.startswith("  what-if          " + WHAT_IF) for line in lines)
    # Studied with --robust 0: no robust plan row in the what-if (it printed "-" and "-" before);
    # with the robust plans designed, the row, "-" where none met the request.
    assert d["what_if"]["studied"]["robust_probability"] is None
    assert not any("robust plan cycle" in line for line in lines)
    w = json.loads(json.dumps(d["what_if"]))
    w["studied"] |= {"robust_probability": 0.99, "robust_form": "varying", "robust_cycle_time_s": 0.488}
    w["changed"] |= {"robust_probability": 0.99}
    (row,) = [line for line in what_if_lines(w) if "robust plan cycle" in line]
    assert row.split()[4:] == ["0.488", "(varying)", "-"]
    rc, text, err = _main("study", "--analyze", out, "--json")
    assert rc == 0, err
    assert json.loads(text)["contributors"] == d["contributors"]


def test_analyze_draws_what_to_tighten_from_the_table_it_prints(
    default_study: tuple[dict[str, Any], Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--analyze DIR --plot F`` writes a figure (it wrote none before, and said nothing): the
    tornado in the printed table's order, one success-by-decile panel per failure region, each
    panel's points the region's own success."""
    pytest.importorskip("matplotlib")
    import numpy as np

    import peginsert.study.plots as study_plots

    d, out = default_study
    png = tmp_path / "tighten.png"
    # The figure drawn, and saved as it would be (one analysis: each takes seconds).
    drawn: list[Any] = []
    save = study_plots._save

    def keep(fig: Any, path: Any) -> Any:
        drawn.append(fig)
        return save(fig, path)

    monkeypatch.setattr(study_plots, "_save", keep)
    rc, text, err = _main("study", "--analyze", out, "--plot", png)
    assert rc == 0, err
    assert text.splitlines()[-1] == f"wrote the contributors' figure to {png}"
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = drawn
    c = d["contributors"]
    (tornado,) = [a for a in fig.axes if a.get_title().startswith("what to tighten")]
    labels = sorted(zip(tornado.get_yticks(), tornado.get_yticklabels()), key=lambda p: -p[0])
    assert [t.get_text().split(" (")[0] for _, t in labels] == [q["name"] for q in c["quantities"]]
    assert all(t.get_fontsize() >= 9 for _, t in labels)
    panels = [a for a in fig.axes if a.get_title().startswith("success by decile")]
    assert [a.get_title() for a in panels] == [f"success by decile: {r['name']}" for r in c["regions"]]
    for ax, region in zip(panels, c["regions"], strict=True):
        (line,) = ax.get_lines()[:1]
        np.testing.assert_allclose(line.get_ydata(), 100 * np.asarray(region["success"]), rtol=1e-12)
        unit = DISPLAY_UNITS.get(region["name"], ("", 1.0))[0]
        assert ax.get_xlabel() == (f"{region['name']} ({unit})" if unit else region["name"])


@pytest.mark.parametrize(
    "option",
    [
        ("--n", "100"),
        ("--seed", "0"),
        ("--out", "{tmp}/x"),
        ("--resume",),
        ("--what-if", WHAT_IF),
        ("--vplus", "{tmp}/p.v2"),
    ],
    ids=lambda o: o[0],
)
def test_analyze_refuses_the_options_it_cannot_honour(
    default_study: tuple[dict[str, Any], Path], tmp_path: Path, option: tuple[str, ...]
) -> None:
    """Before, ``--analyze`` ignored ``--n``, ``--what-if`` and the rest without a word."""
    _, out = default_study
    given = [o.format(tmp=tmp_path) for o in option]
    rc, text, err = _main("study", "--analyze", out, *given)
    assert rc == 2 and text == "", err
    assert err.startswith(f"peginsert study: error: {option[0]}") and f"does not apply with --analyze {out}" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ("hole_chamfer_width.sigma*=0.5", "what_if"),
        ("dz.sigma*=-0.5", "what_if.dz.sigma"),
        ("dz.bounds=[1e-5, -1e-5]", "what_if.dz.bounds"),
        ("dz.spread*=2", "what_if.dz"),
    ],
)
def test_a_bad_what_if_exits_2_naming_it_before_anything_runs(change: str, field: str) -> None:
    rc, text, err = _main("study", "--no-progress", "--what-if", change)
    assert rc == 2 and text == "" and field in err, err


def test_analyzing_a_directory_without_rows_exits_2(tmp_path: Path) -> None:
    rc, text, err = _main("study", "--analyze", tmp_path)
    assert rc == 2 and text == "" and str(tmp_path) in err


def test_a_what_if_toml_replaces_the_tolerances_it_lists(tmp_path: Path) -> None:
    changed = tmp_path / "tighter.toml"
    changed.write_text(
        '[tolerances]\npeg_chamfer_width = { distribution = "uniform", bounds = [0.000975, 0.001025] }\n',
        encoding="utf-8",
    )
    rc, text, err = _main(
        "study", "--n", "600", "--json", "--no-worst-case", "--robust", "0", "--no-progress", "--what-if", changed
    )
    assert rc == 0, err
    w = json.loads(text)["what_if"]
    assert w["change"] == str(changed) and w["quantities"] == ["peg_chamfer_width"]
    # The same change as sigma*=0.5: the inner half of the range, weight 2 on the rows inside.
    assert w["reweighted"]["ess"] == pytest.approx(300, rel=0.1)
    rc, text, err = _main(
        "study",
        "--n",
        "600",
        "--json",
        "--no-worst-case",
        "--robust",
        "0",
        "--no-progress",
        "--what-if",
        "peg_chamfer_width.sigma*=0.5",
    )
    assert (
        rc == 0 and json.loads(text)["what_if"]["changed"]["success_probability"] == w["changed"]["success_probability"]
    )
    unvaried = tmp_path / "unvaried.toml"
    unvaried.write_text(
        '[tolerances]\nhole_chamfer_width = { distribution = "uniform", bounds = [0.0, 1e-5] }\n', encoding="utf-8"
    )
    rc, text, err = _main("study", "--no-progress", "--what-if", unvaried)
    assert rc == 2 and text == "" and "what_if" in err and "hole_chamfer_width" in err
