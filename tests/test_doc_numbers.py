"""The headline numbers printed in README.md and docs/envs.md are the shipped report's
(report/results.json, the file report/report.md is built from): each is pulled out by a
regex around a stable phrase and compared, rounded to its printed digits, with the value
computed from results.json. A reworded phrase fails with the phrase named; a stale number
fails with the doc's and the report's values."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "report" / "results.json"
MINUS = "\u2212"  # the docs print changes with a typographic minus
NUM = r"([\u2212-]?\d+(?:\.\d+)?)"  # a printed number, its sign included

pytestmark = pytest.mark.skipif(not RESULTS.exists(), reason="no shipped report/results.json")


def _text(name: str) -> str:
    """The doc with every run of whitespace (line breaks too) as one space."""
    return re.sub(r"\s+", " ", (ROOT / name).read_text(encoding="utf-8"))


def _find(doc: str, text: str, pattern: str) -> tuple[str, ...]:
    m = re.search(pattern, text)
    assert m is not None, (
        f"{doc}: phrase not found (reworded?): /{pattern}/; update tests/test_doc_numbers.py "
        "together with the doc"
    )
    return m.groups()


def _printed(doc: str, what: str, printed: str, value: float) -> None:
    """`printed` is `value` rounded to the printed number of decimals."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    want = f"{value:.{decimals}f}"
    got = printed.replace(MINUS, "-")
    if float(want) == 0.0:
        want = want.lstrip("-")  # -0.0 is printed as 0.0
    assert got == want, f"{doc}: {what} is printed as {printed}, the shipped report gives {want} ({value!r})"


def _count(doc: str, what: str, printed: str, value: int) -> None:
    """A printed count ("none" is 0) equals the report's."""
    got = 0 if printed == "none" else int(printed)
    assert got == value, f"{doc}: {what} is printed as {printed}, the shipped report gives {value}"


def _interval_and_heading(
    doc: str, report: dict[str, Any], interval: tuple[str, ...], heading: tuple[str, ...]
) -> None:
    """The reduction's printed interval (low, high %) and the survivors' heading (count,
    residual mrad, LQI mrad) equal the report's."""
    _printed(doc, "reduction interval low (%)", interval[0], report["change_ci_pct"][0])
    _printed(doc, "reduction interval high (%)", interval[1], report["change_ci_pct"][1])
    _count(doc, "draws both fly", heading[0], report["both_fly"])
    _printed(doc, "residual heading (mrad)", heading[1], report["both_res_phi_mrad"])
    _printed(doc, "LQI heading (mrad)", heading[2], report["both_lqi_phi_mrad"])


@pytest.fixture(scope="module")
def report() -> dict[str, Any]:
    """The headline values from results.json (mm, %, counts, s)."""
    res = json.loads(RESULTS.read_text())
    held = res["held_out"]
    s, p = held["summary"], held["paired_with_lqi"]["LQI + residual"]
    lqi, lrn = s["LQI"], s["LQI + residual"]
    crashed = held["per_draw"]["LQI"]["crashed"]
    crash_times = [t for t, c in zip(held["per_draw"]["LQI"]["crash_time_s"], crashed, strict=True) if c]
    tc = res["thesis_cases"]
    flights = {
        case: (tc[case]["LQI"]["mean_rms_position_m"], tc[case]["LQI + residual"]["mean_rms_position_m"])
        for case in ("nominal", "perturbed")
    }
    for case in ("nominal", "perturbed"):  # the docs print these as completed flights
        assert tc[case]["LQI"]["lost_at_s"] is None and tc[case]["LQI + residual"]["lost_at_s"] is None
    thesis_pf = tc["nominal, thesis prefilters"]
    pw = held["paired_with_per_wing_lqi"]["LQI + residual"]
    return {
        "episodes": lqi["episodes"],
        "seed": held["seed"],
        "lqi_mm": 1e3 * lqi["mean_rms_position_m"],
        "res_mm": 1e3 * lrn["mean_rms_position_m"],
        "lqi_ci_mm": [1e3 * v for v in lqi["mean_rms_position_ci95"]],
        "res_ci_mm": [1e3 * v for v in lrn["mean_rms_position_ci95"]],
        "change_pct": -100 * p["rms_position_reduction"],
        "lqi_crash_pct": 100 * lqi["crash_rate"],
        "res_crash_pct": 100 * lrn["crash_rate"],
        "lqi_crash_ci_pct": [100 * v for v in lqi["crash_rate_ci95"]],
        "res_crash_ci_pct": [100 * v for v in lrn["crash_rate_ci95"]],
        "lqi_losses": sum(bool(c) for c in crashed),
        "flown_of_losses": p["lqi_crashes_where_learned_survives"],
        "new_losses": p["learned_crashes_where_lqi_survives"],
        "both_fly": p["both_survive"],
        "both_lqi_mm": 1e3 * p["lqi_rms_position_both_survive_m"],
        "both_res_mm": 1e3 * p["learned_rms_position_both_survive_m"],
        "both_change_pct": -100 * p["rms_position_reduction_both_survive"],
        "crash_window_s": (min(crash_times), max(crash_times)),
        "missions_mm": {c: (1e3 * a, 1e3 * b) for c, (a, b) in flights.items()},
        "missions_change_pct": {c: 100 * (b / a - 1) for c, (a, b) in flights.items()},
        "thesis_pf_lost_s": (thesis_pf["LQI"]["lost_at_s"], thesis_pf["LQI + residual"]["lost_at_s"]),
        "change_ci_pct": [100 * v for v in p["rms_position_reduction_ci95"]],
        "both_lqi_phi_mrad": 1e3 * p["lqi_rms_phi_both_survive_rad"],
        "both_res_phi_mrad": 1e3 * p["learned_rms_phi_both_survive_rad"],
        "per_wing_mm": 1e3 * s["LQI (per-wing timing)"]["mean_rms_position_m"],
        "per_wing_crash_pct": 100 * s["LQI (per-wing timing)"]["crash_rate"],
        "per_wing_change_pct": 100 * pw["rms_position_reduction"],
        "per_wing_both_fly": pw["both_survive"],
        "per_wing_lqi_phi_mrad": 1e3 * pw["lqi_rms_phi_both_survive_rad"],
        "per_wing_res_phi_mrad": 1e3 * pw["learned_rms_phi_both_survive_rad"],
    }


def test_report_values_are_self_consistent(report: dict[str, Any]) -> None:
    # The crash rate and the loss count are one number (31 of 200 = 15.5 %).
    assert report["lqi_losses"] == round(report["lqi_crash_pct"] * report["episodes"] / 100)
    assert report["both_fly"] + report["lqi_losses"] + report["new_losses"] <= report["episodes"]


def test_readme_headline(report: dict[str, Any]) -> None:
    doc = "README.md"
    text = _text(doc)
    (episodes,) = _find(
        doc, text, r"The shipped report \(`report/report\.md`, (\d+) held-out uncertainty draws\)"
    )
    _count(doc, "held-out draws", episodes, report["episodes"])
    lqi, res, change, c_lqi, c_res, flown, losses, new = _find(
        doc,
        text,
        rf"cuts the mean RMS position error from {NUM} to {NUM} mm \({NUM} %\) and the crash rate "
        rf"from {NUM} % to {NUM} %, flying (\d+) of the (\d+) draws the LQI loses "
        r"and losing (none|\d+) it flies",
    )
    _printed(doc, "LQI mean RMS (mm)", lqi, report["lqi_mm"])
    _printed(doc, "residual mean RMS (mm)", res, report["res_mm"])
    _printed(doc, "RMS change (%)", change, report["change_pct"])
    _printed(doc, "LQI crash rate (%)", c_lqi, report["lqi_crash_pct"])
    _printed(doc, "residual crash rate (%)", c_res, report["res_crash_pct"])
    _count(doc, "draws flown of the LQI's losses", flown, report["flown_of_losses"])
    _count(doc, "LQI losses", losses, report["lqi_losses"])
    _count(doc, "losses where the LQI flies", new, report["new_losses"])
    nom_lqi, nom_res = _find(doc, text, rf"on the thesis's nominal mission {NUM} → {NUM} mm")
    _printed(doc, "nominal mission, LQI (mm)", nom_lqi, report["missions_mm"]["nominal"][0])
    _printed(doc, "nominal mission, residual (mm)", nom_res, report["missions_mm"]["nominal"][1])
    _interval_and_heading(
        doc,
        report,
        _find(doc, text, rf"paired bootstrap interval of the reduction is {NUM} to {NUM} %"),
        _find(
            doc,
            text,
            rf"on the (\d+) draws both fly, its RMS heading error is {NUM} mrad against the LQI's {NUM}",
        ),
    )
    pw_mm, pw_change = _find(doc, text, rf"per-wing timing \({NUM} mm\) the reduction is {NUM} %")
    _printed(doc, "per-wing LQI (mm)", pw_mm, report["per_wing_mm"])
    _printed(doc, "reduction against the per-wing LQI (%)", pw_change, report["per_wing_change_pct"])
    res_phi, lqi_phi = _find(doc, text, rf"with a heading error of {NUM} against {NUM} mrad")
    _printed(
        doc, "residual heading against the per-wing LQI (mrad)", res_phi, report["per_wing_res_phi_mrad"]
    )
    _printed(doc, "per-wing LQI heading (mrad)", lqi_phi, report["per_wing_lqi_phi_mrad"])


def test_envs_doc_headline_table(report: dict[str, Any]) -> None:
    doc = "docs/envs.md"
    text = _text(doc)
    episodes, seed = _find(
        doc, text, r"Shipped report headline \(`report/report\.md`, (\d+) held-out draws, Hover, seed (\d+)\)"
    )
    _count(doc, "held-out draws", episodes, report["episodes"])
    _count(doc, "held-out seed", seed, report["seed"])
    b = r"\**"  # optional bold
    row = _find(doc, text, rf"\| crash rate \| {NUM} % \[{NUM}, {NUM}\] \| {b}{NUM} %{b} \[{NUM}, {NUM}\] \|")
    want = [
        report["lqi_crash_pct"],
        *report["lqi_crash_ci_pct"],
        report["res_crash_pct"],
        *report["res_crash_ci_pct"],
    ]
    for i, (printed, value) in enumerate(zip(row, want, strict=True)):
        _printed(doc, f"crash-rate row, entry {i}", printed, value)
    row = _find(
        doc,
        text,
        rf"\| mean RMS position error \| {NUM} mm \[{NUM}, {NUM}\] \| "
        rf"{b}{NUM} mm{b} \[{NUM}, {NUM}\] \({NUM} %\) \|",
    )
    want = [
        report["lqi_mm"],
        *report["lqi_ci_mm"],
        report["res_mm"],
        *report["res_ci_mm"],
        report["change_pct"],
    ]
    for i, (printed, value) in enumerate(zip(row, want, strict=True)):
        _printed(doc, f"mean-RMS row, entry {i}", printed, value)
    n, lqi, res, change = _find(
        doc, text, rf"\| on the (\d+) draws both fly \| {NUM} mm \| {b}{NUM} mm{b} \({NUM} %\) \|"
    )
    _count(doc, "draws both fly", n, report["both_fly"])
    _printed(doc, "both-fly LQI (mm)", lqi, report["both_lqi_mm"])
    _printed(doc, "both-fly residual (mm)", res, report["both_res_mm"])
    _printed(doc, "both-fly change (%)", change, report["both_change_pct"])
    lqi_n, res_n = _find(doc, text, rf"\| crashes where the other survives \| {b}(\d+){b} \| {b}(\d+){b} \|")
    _count(doc, "LQI crashes where the residual survives", lqi_n, report["flown_of_losses"])
    _count(doc, "residual crashes where the LQI survives", res_n, report["new_losses"])
    for case in ("nominal", "perturbed"):
        lqi, res, change = _find(
            doc, text, rf"\| thesis {case} mission \(gentle\) \| {NUM} mm \| {b}{NUM} mm{b} \({NUM} %\) \|"
        )
        _printed(doc, f"{case} mission, LQI (mm)", lqi, report["missions_mm"][case][0])
        _printed(doc, f"{case} mission, residual (mm)", res, report["missions_mm"][case][1])
        _printed(doc, f"{case} mission change (%)", change, report["missions_change_pct"][case])


def test_envs_doc_goals_and_crash_statements(report: dict[str, Any]) -> None:
    doc = "docs/envs.md"
    text = _text(doc)
    (change,) = _find(doc, text, rf"Against the goals: the mean RMS position error is {NUM} % lower")
    _printed(doc, "goal paragraph RMS reduction (%)", change, -report["change_pct"])
    flown, losses, new = _find(
        doc, text, r"residual flies (\d+) of the (\d+) draws LQI loses and loses (none|\d+) that LQI flies"
    )
    _count(doc, "goal paragraph: draws flown of the LQI's losses", flown, report["flown_of_losses"])
    _count(doc, "goal paragraph: LQI losses", losses, report["lqi_losses"])
    _count(doc, "goal paragraph: losses where the LQI flies", new, report["new_losses"])
    first, second = _find(
        doc, text, rf"With the thesis prefilters both are lost in the climb \({NUM} vs {NUM} s\)"
    )
    lost = report["thesis_pf_lost_s"]
    assert None not in lost, "results.json: a thesis-prefilter mission is no longer lost"
    # (Printed residual first; compared as a pair whatever the order.)
    assert sorted([first, second]) == sorted(f"{t:.2f}" for t in lost), (
        f"{doc}: thesis-prefilter losses printed as {first} vs {second} s, the shipped report gives "
        f"LQI {lost[0]:.2f} s, residual {lost[1]:.2f} s"
    )
    rate, n = _find(
        doc, text, rf"\| 3 s \| 0 % \(20 seeds\) / {NUM} % \(the report's (\d+) held-out draws\) \|"
    )
    _printed(doc, "Hover-row LQI crash rate (%)", rate, report["lqi_crash_pct"])
    _count(doc, "Hover-row draws", n, report["episodes"])
    rate, n, lo, hi = _find(
        doc,
        text,
        rf"LQI's Hover crashes \({NUM} % of the report's (\d+) held-out draws, `report/results\.json`\) "
        rf"all happen in the first {NUM}–{NUM} s",
    )
    _count(doc, "randomisation paragraph draws", n, report["episodes"])
    _printed(doc, "randomisation paragraph LQI crash rate (%)", rate, report["lqi_crash_pct"])
    _printed(doc, "first LQI crash (s)", lo, report["crash_window_s"][0])
    _printed(doc, "last LQI crash (s)", hi, report["crash_window_s"][1])


def test_envs_doc_what_the_report_now_shows(report: dict[str, Any]) -> None:
    """docs/envs.md, session 28: the reduction's interval, the survivors' heading and the
    per-wing LQI, as the shipped report gives them."""
    doc = "docs/envs.md"
    text = _text(doc)
    change, lo, hi = _find(
        doc, text, rf"A paired bootstrap over the 200 draws gives {NUM} % \[{NUM}, {NUM}\] %"
    )
    _printed(doc, "reduction (%)", change, -report["change_pct"])
    _interval_and_heading(
        doc,
        report,
        (lo, hi),
        _find(
            doc,
            text,
            rf"On the (\d+) draws both fly the residual's heading is worse: {NUM} against {NUM} mrad RMS",
        ),
    )
    pw_mm, pw_crash, pw_change = _find(
        doc, text, rf"flies the held-out draws at {NUM} mm with {NUM} % crashes; the residual is {NUM} %"
    )
    _printed(doc, "per-wing LQI (mm)", pw_mm, report["per_wing_mm"])
    _printed(doc, "per-wing LQI crash rate (%)", pw_crash, report["per_wing_crash_pct"])
    _printed(doc, "reduction against the per-wing LQI (%)", pw_change, report["per_wing_change_pct"])
    both, res_phi, lqi_phi = _find(
        doc, text, rf"heading on the (\d+) draws both fly is {NUM} mrad RMS against the per-wing LQI's {NUM}"
    )
    _count(doc, "draws both fly (per-wing LQI)", both, report["per_wing_both_fly"])
    _printed(
        doc, "residual heading against the per-wing LQI (mrad)", res_phi, report["per_wing_res_phi_mrad"]
    )
    _printed(doc, "per-wing LQI heading (mrad)", lqi_phi, report["per_wing_lqi_phi_mrad"])
