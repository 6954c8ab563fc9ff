"""The thesis controller and mission through the Python API and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from flapmav_env import (
    VehicleParams,
    climb_stability,
    errors,
    lqi_gains,
    normal_form,
    thesis_mission_schedule,
)
from flapmav_env.mission import THESIS_ENVELOPE, fly_mission, fly_missions

PRINTED = {
    "Kx": [246.8428, 38.6482, 141.4214],
    "Ky": [289.8246, 269.9916, 135.0928, 32.0549, 100.0000],
    "Kz": [-293.4974, 124.3060, -70.7107, 103.6758, 4.9139],
    "Kphi": [18.2674, 11.6848, 10.0000],
}


def _error_systems(g: float, b5: float) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    ax = np.array([[0, 1, 0], [0, 0, 0], [1, 0, 0]], float)
    bx = np.array([[0], [1], [0]], float)
    ay = np.zeros((5, 5))
    ay[0, 1] = ay[1, 2] = ay[2, 3] = ay[4, 0] = 1
    by = np.array([[0], [0], [0], [g], [0]])
    az = np.zeros((5, 5))
    az[0, 1] = az[2, 0] = az[3, 4] = 1
    az[3, 1], az[4, 3] = b5, b5 * g
    bz = np.array([[0], [1], [0], [0], [0]], float)
    return {
        "Kx": (ax, bx, np.diag([50.0, 1, 20]), 0.001),
        "Ky": (ay, by, np.diag([30.0, 1, 1, 1, 10]), 0.001),
        "Kz": (az, bz, np.diag([5000.0, 1, 500, 1, 1]), 0.1),
        "Kphi": (ax, bx, np.eye(3), 0.01),
    }


def test_gains_match_scipy_and_print() -> None:
    k = lqi_gains()
    assert k["g"] == 9.82 and k["b5"] == pytest.approx(77.3034, rel=1e-4)
    for name, (a, b, q, r) in _error_systems(k["g"], k["b5"]).items():
        p = scipy.linalg.solve_continuous_are(a, b, q, np.array([[r]]))
        np.testing.assert_allclose(k[name], (b.T @ p / r)[0], rtol=1e-9)
        np.testing.assert_allclose(k[name], PRINTED[name], rtol=1e-4)
    for loop in k["closed_loop_eigenvalues"]:
        assert all(re < 0 for re, _ in loop)


def _climb_loop(u0: float, kz: np.ndarray, b5: float, g: float) -> np.ndarray:
    """The closed z-θ loop about a steady climb at body speed u0, built here from its
    equations (docs/model.md): ż = w − u0·θ, ẇ = Λ3 + u0·q, İ = z, θ̇ = q,
    q̇ = b5·(Λ3 + g·θ), Λ3 = −Kz·[z, w, I, θ, η] with η = q − b5·w (Eq. 6.53-6.56)."""
    to_e = np.eye(5)  # (z, w, I, θ, q) -> (e9, e10, e11, θ, η)
    to_e[4, 1] = -b5
    lam = -kz @ to_e
    a = np.zeros((5, 5))
    a[0, 1], a[0, 3] = 1.0, -u0
    a[1] = lam
    a[1, 4] += u0
    a[2, 0] = 1.0
    a[3, 4] = 1.0
    a[4] = b5 * lam
    a[4, 3] += b5 * g
    return a


def test_climb_speed_limit() -> None:
    speeds = [0.0, 0.18, 1 / np.e]
    u_crit, abscissa = climb_stability(speeds)
    k = lqi_gains()
    kz, b5, g = np.array(k["Kz"]), k["b5"], k["g"]

    def sigma(u0: float) -> float:
        return float(np.linalg.eigvals(_climb_loop(u0, kz, b5, g)).real.max())

    np.testing.assert_allclose(abscissa, [sigma(u) for u in speeds], rtol=1e-9, atol=1e-12)
    assert u_crit == pytest.approx(scipy.optimize.brentq(sigma, 0.1, 0.4, xtol=1e-15), rel=1e-9)
    assert u_crit == pytest.approx(0.266, abs=0.0005)  # docs/model.md
    assert abscissa[0] < 0 and abscissa[1] < 0 and abscissa[2] > 0  # gentle peak stable, thesis peak not


def test_schedule_is_the_reconstructed_mission() -> None:
    s = thesis_mission_schedule()
    assert [t for t, _ in s] == [0, 5, 20, 40, 60, 80, 90]
    assert list(s[4][1]) == [1.0, 2.0, 0.5, 0.15]


def test_truth_model_missions_meet_envelopes() -> None:
    nominal, perturbed = fly_missions(
        [{"case": "nominal", "record": False}, {"case": "perturbed", "record": False}]
    )
    for r in (nominal, perturbed):
        assert not r["lost"]
        e = r["max_abs_error"]
        # Envelope e_phi <= 0.06 rad; the default per-wing timing holds 0.02 (right-wing: 0.057).
        assert e["x"] <= 0.02 and e["y"] <= 0.05 and e["z"] <= 0.1 and e["phi"] <= 0.02
        assert r["max_abs_pitch_rad"] <= THESIS_ENVELOPE["theta"]
    assert perturbed["carrier_hz"] == pytest.approx(207.446, abs=1e-3)
    # The integrators absorb the carrier mismatch with faster, larger strokes.
    assert perturbed["input_mean"][0] == pytest.approx(0.052, abs=0.002)
    assert perturbed["input_mean"][2] == pytest.approx(0.552, abs=0.002)


def test_input_swing_at_the_climb_matches_figs_7_7_and_7_13_but_not_their_levels() -> None:
    """Sec. 7.1/7.2 text: u swings over 0.41-0.43 (nominal) and 0.49-0.515 (perturbed) near
    t = 20 s. The nominal width (0.02) is reproduced; the perturbed swing is 0.020, narrower than
    the text's 0.025; the levels violate hover, (1 + u) a / 0.5 = w*/w0 (docs/model.md, "The input
    levels of Figs. 7.7 and 7.13")."""
    flights = [
        {
            "case": c,
            "fidelity": "averaged",
            "prefilter": "thesis",
            "measurement": "instantaneous",
            "duration_s": 20.5,
        }
        for c in ("nominal", "perturbed")
    ]
    ratio = {"nominal": 1.0, "perturbed": 240.9937 / 207.446}
    measured = {"nominal": 0.01958, "perturbed": 0.01985}  # docs/model.md: "0.020 here"
    text = {"nominal": 0.43 - 0.41, "perturbed": 0.515 - 0.49}
    for f, r in zip(flights, fly_missions(flights), strict=True):
        t, u = r["log"]["time_s"], r["log"]["inputs"]
        near = (t > 19.99) & (t < 20.01)
        width = float(np.ptp(u[near, 0]))
        assert width == pytest.approx(measured[f["case"]], rel=0.03)
        if f["case"] == "nominal":
            assert width == pytest.approx(text["nominal"], rel=0.03)  # the text's 0.02 holds
        else:
            # Documented mismatch: the perturbed swing is narrower than the text's 0.025.
            assert width < 0.9 * text["perturbed"]
        before = (t > 15) & (t < 19.9)  # steady hover before the climb
        hover = (1 + u[before, 0]) * u[before, 2] / 0.5
        np.testing.assert_allclose(hover, ratio[f["case"]], rtol=1e-3)
        text_level = {"nominal": 1.42 * 0.42 / 0.5, "perturbed": 1.5 * 0.5 / 0.5}[f["case"]]
        assert abs(text_level / hover.mean() - 1) > 0.15  # the simulated balance, not the text's


def test_log_and_time_histories() -> None:
    r = fly_mission(case="nominal", fidelity="averaged", duration_s=6.0)
    log = r["log"]
    n = len(log["time_s"])
    assert (
        log["state"].shape == (n, 12) and log["inputs"].shape == (n, 6) and log["reference"].shape == (n, 4)
    )
    # The heading command at t = 5 s enters through the phi prefilter.
    assert log["reference"][-1, 3] < -0.05 and abs(log["reference"][0, 3]) < 1e-12


def test_bad_options_raise() -> None:
    with pytest.raises(errors.InvalidConfigError, match="prefilter"):
        fly_mission(prefilter="fast")
    with pytest.raises(errors.InvalidConfigError, match="unknown option"):
        fly_mission(speed=3)
    with pytest.raises(errors.InvalidConfigError, match="schedule"):
        fly_mission(schedule=[(1.0, [0, 0, 0, 0])])
    with pytest.raises(errors.InvalidParameterError, match="patch_width_rad"):
        fly_mission(eps=2.0)
    with pytest.raises(errors.DTypeError, match="plant"):
        fly_mission(plant="heavy")
    r = fly_mission(design=VehicleParams.perturbed(), duration_s=1.0, record=False)
    assert r["carrier_hz"] == pytest.approx(207.446, abs=1e-3)
    assert normal_form(VehicleParams.perturbed())["b5"] < 77.3034


def test_cli_mission_json_and_figures(tmp_path: Path) -> None:
    cmd = [
        sys.executable,
        "-m",
        "flapmav_env.cli",
        "mission",
        "--case",
        "nominal",
        "--prefilter",
        "thesis",
        "--json",
    ]
    out = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    assert out["nominal"]["lost"] and 20.5 < out["nominal"]["lost_at_s"] < 24.0
    cmd = [
        sys.executable,
        "-m",
        "flapmav_env.cli",
        "figures",
        "--out",
        str(tmp_path),
        "--fidelity",
        "averaged",
    ]
    paths = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()
    assert len(paths) == 13 and all(Path(p).stat().st_size > 10_000 for p in paths)
    from flapmav_env.figures import magnify_centre

    # The magnified windows: t = 20 s, or the middle of a flight too short for it.
    assert magnify_centre(np.array([0.0, 120.0])) == 20.0
    assert magnify_centre(np.array([0.0, 5.0])) == 2.5


def test_mission_json_and_input_ranges() -> None:
    from flapmav_env.mission import jsonable

    r = fly_mission(duration_s=2.0, record=False)  # hover at trim: every input near its trim
    np.testing.assert_allclose(r["input_min"], [0, 0, 0.5, 0.5, 0.5, 0.5], atol=1e-3)
    np.testing.assert_allclose(r["input_max"], [0, 0, 0.5, 0.5, 0.5, 0.5], atol=1e-3)
    assert jsonable((float("nan"), 1.0, [np.inf])) == [None, 1.0, [None]]


def test_format_table_columns_and_rows() -> None:
    """`flapmav mission`'s table: label, then max |e| and RMS per axis in AXES order, max |θ|,
    outcome; every value in its own column (distinct numbers show a swap)."""
    from flapmav_env.mission import format_table

    real = fly_mission(duration_s=0.02, record=False)  # the keys a result really has
    done = {
        **real,
        "max_abs_error": {"x": 0.0111, "y": 0.0222, "z": 0.0333, "phi": 0.0044},
        "rms_error": {"x": 0.0011, "y": 0.0022, "z": 0.0033, "phi": 0.00044},
        "max_abs_pitch_rad": 0.0321,
    }
    lost = {**done, "lost": True, "lost_at_s": 41.9066, "lost_reason": "tilt"}
    lines = format_table([("nominal", done), ("perturbed", lost)]).splitlines()
    head = (
        f"{'flight':34s} "
        "  max|e_x|       rms   max|e_y|       rms   max|e_z|       rms max|e_phi|       rms"
        "   max|θ|  outcome"
    )
    assert lines[0] == head and lines[1] == "-" * len(head) and len(lines) == 4
    cells = "    0.0111    0.0011     0.0222    0.0022     0.0333    0.0033     0.0044    0.0004"
    assert lines[2] == f"{'nominal':34s} {cells}   0.0321  completed"
    assert lines[3] == f"{'perturbed':34s} {cells}   0.0321  lost at 41.91 s (tilt)"


class _Clock:
    """A fake `time.perf_counter` that advances only when the timed function runs."""

    def __init__(self, durations: list[float]) -> None:
        self.t, self.durations, self.calls = 0.0, list(durations), 0

    def perf_counter(self) -> float:
        return self.t

    def work(self) -> None:
        self.t += self.durations[self.calls]
        self.calls += 1


def test_bench_rates_are_work_over_elapsed_time(monkeypatch: pytest.MonkeyPatch) -> None:
    """`flapmav bench`'s rates: a window runs until at least `min_time_s` has passed and is
    worth work × calls / elapsed; `_rate` warms up once and keeps the fastest window, and
    `batch_scaling` the fastest of each thread count; `mission_time` the shortest round."""
    from types import SimpleNamespace

    from flapmav_env import bench

    clock = _Clock([0.5, 0.25, 0.25, 0.5])
    monkeypatch.setattr(bench, "time", SimpleNamespace(perf_counter=clock.perf_counter))
    assert bench._window(clock.work, 10.0, 1.0) == 30.0  # 3 calls in exactly 1 s
    assert clock.calls == 3
    # Warm-up 1 s (not timed), then windows of 2, 4 and 2 s for one unit each.
    clock = _Clock([1.0, 2.0, 4.0, 2.0])
    monkeypatch.setattr(bench, "time", SimpleNamespace(perf_counter=clock.perf_counter))
    assert bench._rate(clock.work, 1.0, min_time_s=1.0, rounds=3) == 0.5 and clock.calls == 4
    # Thread scaling: the best window of each thread count, over interleaved windows.
    steppers = {1: lambda: None, 2: lambda: None}
    windows = {steppers[1]: iter([10.0, 30.0, 20.0, 5.0]), steppers[2]: iter([15.0, 12.0, 40.0, 1.0])}
    monkeypatch.setattr(bench, "_batch_stepper", lambda n, threads, integrator: (steppers[threads], 7))
    monkeypatch.setattr(bench, "_window", lambda fn, work, t: next(windows[fn]))
    assert bench.batch_scaling(64, rounds=4) == (30.0, 40.0)
    # The mission's wall time: the best (shortest) of the rounds.
    clock = _Clock([3.0, 1.0, 2.0])
    monkeypatch.setattr(bench, "time", SimpleNamespace(perf_counter=clock.perf_counter))
    monkeypatch.setattr("flapmav_env.mission.fly_missions", lambda flights, num_threads: clock.work())
    assert bench.mission_time(rounds=3) == 1.0 and clock.calls == 3


def test_bench_table_ratios(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """The bench table's derived numbers from synthetic rates: thread scaling r2 / r1,
    impulse split over RK4, frame split over the default, Rust over NumPy, memory in MiB."""
    from flapmav_env import bench

    scaling = {1: (100.0, 150.0), 64: (1000.0, 1900.0), 1024: (4000.0, 7000.0)}
    by_integrator = {"rk4": 500.0, "frame_split": 3800.0}

    def batch_rate(
        n: int, threads: int, t: float, integrator: str = "impulse_rk4", unequal_rates: bool = False
    ) -> float:
        return 1200.0 if unequal_rates else by_integrator[integrator]

    monkeypatch.setattr(bench, "batch_scaling", lambda n, t: scaling[n])
    monkeypatch.setattr(bench, "batch_rate", batch_rate)
    monkeypatch.setattr(bench, "numpy_rate", lambda n: 50.0)
    monkeypatch.setattr(bench, "env_rates", lambda n: (12345.0, 678.0))
    monkeypatch.setattr(bench, "mission_time", lambda integrator="impulse_rk4": 1.5)
    monkeypatch.setattr(bench, "vehicle_size_bytes", lambda: 1024)
    assert bench.main(quick=True) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1] == "memory: 1024 bytes per vehicle (16.0 MiB for 16384 vehicles)"
    assert out[3:6] == [
        f"{1:10d} {'100':>20s} {'150':>20s} {'1.50':>8s}",
        f"{64:10d} {'1,000':>20s} {'1,900':>20s} {'1.90':>8s}",
        f"{1024:10d} {'4,000':>20s} {'7,000':>20s} {'1.75':>8s}",
    ]
    text = "\n".join(out)
    assert "N=64, 2 threads: 500 beats/s (impulse split is 3.8x faster)" in text
    assert "N=64, 2 threads: 3,800 beats/s (2.00x the default)" in text
    assert "50 beats/s -> Rust is 10x faster with the same scheme, 38x at the default" in text
    assert "64 envs): 12,345 env-steps/s" in text and "single env step(): 678 steps/s" in text


def test_y_law_and_beat_mean_options_reach_the_controller() -> None:
    """The y-law and measurement options fly what docs/model.md records for them."""
    averaged = {"fidelity": "averaged", "prefilter": "thesis", "measurement": "instantaneous"}
    averaged["record"] = False
    printed, lqr, truth_printed, truth_lqr, beat_mean = fly_missions(
        [
            {**averaged, "y_law": "printed"},
            {**averaged, "y_law": "lqr"},
            {"y_law": "printed", "duration_s": 25.0, "record": False},
            {"y_law": "lqr", "duration_s": 25.0, "record": False},
            {"measurement": "beat_mean", "record": False},
        ]
    )
    # Both laws hold the same envelope on the averaged mission (max |e_y| 0.0187 / 0.0186 m).
    assert printed["max_abs_error"]["y"] == pytest.approx(0.0187, rel=0.01)
    assert lqr["max_abs_error"]["y"] == pytest.approx(0.0186, rel=0.01)
    assert lqr["max_abs_error"]["y"] < printed["max_abs_error"]["y"] * (1 - 2e-3)
    # In the first 25 s of the truth model (hover on the limit cycle) the LQR-consistent law,
    # whose feedback is g times the printed law's, holds y tighter (measured 6.6x).
    assert truth_lqr["max_abs_error"]["y"] < truth_printed["max_abs_error"]["y"] / 3
    # The plain beat mean: the documented mission-table row (gentle, beat mean, per-wing, nominal).
    assert not beat_mean["lost"]
    # (to the table's printed digits, ±5e-5)
    for axis, want in (("x", 0.0008), ("y", 0.0090), ("z", 0.0623), ("phi", 0.0010)):
        assert beat_mean["max_abs_error"][axis] == pytest.approx(want, abs=5e-5), axis
    assert beat_mean["max_abs_pitch_rad"] == pytest.approx(0.0065, abs=5e-5)


def test_cli_demo_describes_the_flights_it_flew(capsys: pytest.CaptureFixture[str]) -> None:
    """The demo's closing line was fixed text ("from rest it tumbles") whatever the flight
    (session-25 review); it now reports each open-loop flight's outcome."""
    from flapmav_env import cli

    assert cli.main(["demo", "--seconds", "0.1"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.count("stays near hover") == 2, last
    assert cli.main(["demo", "--seconds", "4"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "limit cycle the vehicle drifts off" in last and "from rest it has tipped over" in last, last


def test_cli_figures_say_when_a_flight_was_lost(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The thesis prefilters lose the nominal truth-model flight at ~21.6 s: `figures` says
    so on the console and in the figures' titles (it was silent: session-25 review)."""
    from flapmav_env import cli
    from flapmav_env.figures import _lost_note

    assert _lost_note({"lost": False}) == ""
    lost = {"lost": True, "lost_at_s": 21.613, "lost_reason": "tilt"}
    assert _lost_note(lost) == ": LOST at 21.61 s (tilt)"
    argv = ["figures", "--out", str(tmp_path), "--prefilter", "thesis", "--duration", "23"]
    assert cli.main(argv) == 0
    notes = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("note:")]
    assert len(notes) == 1 and notes[0].startswith("note: the nominal flight was lost at 21.")


def test_cli_version_and_python_m() -> None:
    import flapmav_env

    run = subprocess.run([sys.executable, "-m", "flapmav_env", "--version"], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == f"flapmav {flapmav_env.__version__}"
