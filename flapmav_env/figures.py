"""Figures 7.1–7.13 of the thesis from closed-loop flights (matplotlib, PNG).

Nominal case: Fig. 7.1 (3-D trajectory), 7.2 (positions), 7.3 (attitude),
7.4 (tracking errors), 7.5 (velocities), 7.6 (inputs), 7.7 (magnified uRW, aRW1
around t = 20 s), 7.8 (pitch θ and pitch rate q within the wingbeats around
t = 20 s). Perturbed case: 7.9 (positions), 7.10 (attitude), 7.11 (errors),
7.12 (inputs), 7.13 (magnified)."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from flapmav_env._core import Batch, VehicleParams
from flapmav_env.errors import InvalidConfigError
from flapmav_env.mission import fly_missions
from flapmav_env.render import new_figure


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def trajectory_3d(log: dict[str, np.ndarray], path: Path, title: str) -> Path:
    fig = new_figure(figsize=(6.5, 5))
    ax = fig.add_subplot(projection="3d")
    s, r = log["state"], log["reference"]
    ax.plot(r[:, 0], r[:, 1], r[:, 2], "k--", lw=1, label="desired")
    ax.plot(s[:, 0], s[:, 1], s[:, 2], "C0", lw=1.2, label="actual")
    ax.set_xlabel("x (m, up)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(textwrap.fill(title, 60), fontsize=9)
    ax.legend()
    return _save(fig, path)


def _series(
    log: dict[str, np.ndarray],
    cols: list[tuple[str, np.ndarray, np.ndarray | None, str]],
    path: Path,
    title: str,
) -> Path:
    t = log["time_s"]
    fig = new_figure(figsize=(7, 1.9 * len(cols)))
    axes = fig.subplots(len(cols), 1, sharex=True)
    for ax, (label, y, ref, unit) in zip(np.atleast_1d(axes), cols, strict=True):
        ax.plot(t, y, "C0", lw=1, label=label)
        if ref is not None:
            ax.plot(t, ref, "k--", lw=1, label=label + " desired")
        ax.set_ylabel(f"{label} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.suptitle(textwrap.fill(title, 90), fontsize=9)
    return _save(fig, path)


def positions(log: dict[str, np.ndarray], path: Path, title: str) -> Path:
    s, r = log["state"], log["reference"]
    return _series(
        log,
        [("x", s[:, 0], r[:, 0], "m"), ("y", s[:, 1], r[:, 1], "m"), ("z", s[:, 2], r[:, 2], "m")],
        path,
        title,
    )


def attitude(log: dict[str, np.ndarray], path: Path, title: str) -> Path:
    s, r = log["state"], log["reference"]
    return _series(
        log,
        [("phi", s[:, 3], r[:, 3], "rad"), ("theta", s[:, 4], None, "rad"), ("psi", s[:, 5], None, "rad")],
        path,
        title,
    )


def errors(log: dict[str, np.ndarray], path: Path, title: str) -> Path:
    s, r = log["state"], log["reference"]
    e = s[:, :4] - r
    names = [("e_x (e1)", "m"), ("e_y (e4)", "m"), ("e_z (e9)", "m"), ("e_phi (e12)", "rad")]
    return _series(log, [(n, e[:, k], None, u) for k, (n, u) in enumerate(names)], path, title)


def velocities(log: dict[str, np.ndarray], path: Path, title: str) -> Path:
    s = log["state"]
    names = [("u", "m/s"), ("v", "m/s"), ("w", "m/s"), ("p", "rad/s"), ("q", "rad/s"), ("r", "rad/s")]
    return _series(log, [(n, s[:, 6 + k], None, u) for k, (n, u) in enumerate(names)], path, title)


INPUT_LABELS = ["uRW", "uLW", "aRW1", "aLW1", "aRW2", "aLW2"]


def inputs(log: dict[str, np.ndarray], path: Path, title: str) -> Path:
    u = log["inputs"]
    units = ["-", "-", "rad", "rad", "rad", "rad"]
    return _series(log, [(n, u[:, k], None, units[k]) for k, n in enumerate(INPUT_LABELS)], path, title)


def magnified(
    log: dict[str, np.ndarray], path: Path, title: str, center_s: float = 20.0, half_s: float = 0.05
) -> Path:
    t = log["time_s"]
    m = (t >= center_s - half_s) & (t <= center_s + half_s)
    fig = new_figure(figsize=(8, 3))
    axes = fig.subplots(1, 2)
    for ax, k in zip(axes, [0, 2], strict=True):
        ax.step(t[m], log["inputs"][m, k], where="post")
        ax.set_title(INPUT_LABELS[k])
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    fig.suptitle(textwrap.fill(title, 90), fontsize=9)
    return _save(fig, path)


SAMPLES_PER_BEAT = 32
"""Within-beat samples of Fig. 7.8's replay (per right-wing cycle)."""


def pitch_within_beats(
    result: dict[str, Any], options: dict[str, Any], center_s: float = 20.0, half_s: float = 0.1
) -> dict[str, Any] | str:
    """θ and q within the wingbeats of ``[center_s - half_s, center_s + half_s]`` of a
    recorded flight (``fly_mission(**options)``), or why they cannot be had (a str).

    The mission log holds the state at controller updates only (each wing's cycle start).
    The window is replayed on a :class:`Batch` of the flight's plant and carrier from the
    logged state at the window's first cycle start, one right-wing cycle at a time with the
    logged inputs, sampling ``SAMPLES_PER_BEAT`` phases per cycle. A Batch starts both
    wings at λ = 0, so this needs the wings to start their cycles together (per-wing
    timing, as in the symmetric nominal mission: then the left wing lags by ~1e-9 s, which
    one preparatory beat reproduces). The replay is checked against the log: its state at
    every later cycle start must match the flight's (``max_error`` reports by how much).
    """
    log = result["log"]
    t, x, u = log["time_s"], log["state"], log["inputs"]
    # (None means the flight's default, as fly_missions reads it.)
    if (options.get("timing") or "per_wing") != "per_wing":
        return "timing='right_wing' logs no left-wing cycle starts, so the wings' phase offset is unknown"
    w0 = 2.0 * np.pi * result["carrier_hz"]
    beat = 2.0 * np.pi / w0
    # One cluster of log rows per cycle start: the two wings' updates, ~1e-9 s apart.
    starts = np.flatnonzero(np.r_[True, np.diff(t) > 0.25 * beat])
    ends = np.r_[starts[1:], len(t)] - 1
    k0 = int(np.searchsorted(t[starts], center_s - half_s - 1e-12))
    # (Each replayed beat is checked against the next cycle start's logged state.)
    k1 = min(int(np.searchsorted(t[starts], center_s + half_s)), len(starts) - 1)
    if k1 - k0 < 2:
        return "the window holds fewer than two logged wingbeats"
    lag = t[ends[k0:k1]] - t[starts[k0:k1]]
    if (ends[k0:k1] - starts[k0:k1] > 1).any() or (lag > 1e-3 * beat).any():
        return "the wings do not start their cycles together in this window"
    plant = options.get("plant") or VehicleParams.nominal()
    if options.get("eps") is not None:
        plant = plant.replace(patch_width_rad=float(options["eps"]))
    batch = Batch(
        plant,
        num_vehicles=1,
        steps_per_beat=options.get("steps_per_beat"),
        integrator=options.get("integrator") or "impulse_rk4",
        stroke_rule=options.get("stroke_rule") or "physical",
        fidelity=options.get("fidelity") or "blade_element",
    )
    batch.set_carriers(np.array([w0]))
    x0 = x[starts[k0]]
    batch.reset(x0[None])
    # Preparatory beat: the right wing at u = 0 ends its cycle while the left, slowed by
    # delta / 2π, is delta short of its own, as the flight's left wing lags at t_k0 (at
    # least 1e-9 rad, so that it latches each beat's inputs just after the right wing).
    delta = max(w0 * (1.0 + u[starts[k0], 1]) * lag[0], 1e-9)
    prep = u[starts[k0]].copy()
    prep[0], prep[1] = 0.0, -delta / (2.0 * np.pi)
    batch.set_inputs(prep[None])
    batch.step(1)
    t_prep = float(batch.time_s[0])
    batch.set_states(x0[None])  # (time and wing phases kept)
    times, states, err = [], [], np.zeros(2)
    for k in range(k0, k1):
        inputs = u[ends[k]].copy()  # the left wing's update ...
        inputs[[0, 2, 4]] = u[starts[k], [0, 2, 4]]  # ... and the right wing's
        batch.set_inputs(inputs[None])
        tk, xk = batch.step_recorded(1, SAMPLES_PER_BEAT)
        if batch.diverged[0] or not batch.wing_phases_rad[0, 1] > np.pi:
            return "the replay lost the flight's wing phasing"
        times.append(tk[0] - t_prep + t[starts[k0]])
        states.append(xk[0])
        err = np.maximum(err, np.abs(batch.states[0, [4, 10]] - x[starts[k + 1], [4, 10]]))
    xs = np.concatenate(states)
    spans = np.ptp(xs[:, [4, 10]], axis=0)
    if (err > 1e-4 * spans + 1e-12).any():
        return f"the replay departs from the logged flight (|Δθ| {err[0]:.2g} rad, |Δq| {err[1]:.2g} rad/s)"
    return {"time_s": np.concatenate(times), "theta": xs[:, 4], "q": xs[:, 10], "max_error": err}


def pitch_figure(
    log: dict[str, np.ndarray],
    title: str,
    center_s: float = 20.0,
    half_s: float = 0.1,
    within_beats: dict[str, Any] | None = None,
) -> Any:
    """Fig. 7.8 (a matplotlib Figure, two axes): θ and q around `center_s`: the
    within-beat samples of :func:`pitch_within_beats` if given, and the log's
    cycle-start values (dots)."""
    t = log["time_s"]
    m = (t >= center_s - half_s) & (t <= center_s + half_s)
    fig = new_figure(figsize=(7, 4.6))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, (k, name, unit) in zip(axes, [(4, "theta", "rad"), (10, "q", "rad/s")], strict=True):
        if within_beats is not None:
            ax.plot(within_beats["time_s"], within_beats[name], "C0", lw=0.9, label="within beats")
        ax.plot(t[m], log["state"][m, k], "o", color="C1", ms=2.5, label="cycle starts")
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(textwrap.fill(title, 90), fontsize=9)
    return fig


def magnified_pitch(
    log: dict[str, np.ndarray],
    path: Path,
    title: str,
    center_s: float = 20.0,
    half_s: float = 0.1,
    within_beats: dict[str, Any] | None = None,
) -> Path:
    """:func:`pitch_figure` saved as `path`."""
    return _save(pitch_figure(log, title, center_s, half_s, within_beats), path)


def magnify_centre(time_s: np.ndarray, half_s: float = 0.05) -> float:
    """Centre (s) of the magnified windows of Figs 7.7, 7.8 and 7.13: t = 20 s as in the
    thesis (the climb's start), or the middle of a flight that ends before that window."""
    end = float(time_s[-1])
    return 20.0 if end >= 20.0 + half_s else 0.5 * end


def fly_figure_flights(**options: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """The recorded nominal and perturbed flights of the figures (options as
    :func:`flapmav_env.mission.fly_mission`); refuses flights with nothing to plot."""
    nominal, perturbed = fly_missions(
        [{**options, "case": c, "record": True} for c in ("nominal", "perturbed")]
    )
    for case, r in (("nominal", nominal), ("perturbed", perturbed)):
        if r["updates"] == 0:
            raise InvalidConfigError(
                f"the {case} flight logged no controller update in its {r['flown_s']:.4g} s "
                "(`duration_s` must cover at least the first wingbeats), so there is nothing to plot"
            )
    return nominal, perturbed


def _lost_note(flight: dict[str, Any]) -> str:
    """The title's note of a lost flight (its plots end there)."""
    if not flight["lost"]:
        return ""
    return f": LOST at {flight['lost_at_s']:.2f} s ({flight['lost_reason']})"


def thesis_figures(out_dir: str | Path, **options: Any) -> list[Path]:
    """Fly the nominal and perturbed missions with `options` and write Figs 7.1–7.13
    (the directory is made only once the flights have accepted the options)."""
    nominal, perturbed = fly_figure_flights(**options)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return write_figures(out_dir, nominal, perturbed, **options)


def write_figures(
    out_dir: str | Path, nominal: dict[str, Any], perturbed: dict[str, Any], **options: Any
) -> list[Path]:
    """Write Figs 7.1–7.13 of :func:`fly_figure_flights`'s flights into the existing `out_dir`."""
    out = Path(out_dir)
    keys = ("fidelity", "eps", "prefilter", "measurement")
    tag = ", ".join(f"{k}={options[k]}" for k in keys if k in options)
    ln, lp = nominal["log"], perturbed["log"]
    model = "averaged-model" if options.get("fidelity") == "averaged" else "blade-element"
    nt = f"nominal {model} simulation" + (f" ({tag})" if tag else "") + _lost_note(nominal)
    pt = f"perturbed {model} simulation" + (f" ({tag})" if tag else "") + _lost_note(perturbed)

    cn, cp = magnify_centre(ln["time_s"]), magnify_centre(lp["time_s"])
    # Fig. 7.8 spans 0.2 s as the thesis's (19.9-20.1 s).
    c8 = magnify_centre(ln["time_s"], half_s=0.1)
    beats = pitch_within_beats(nominal, options, c8, 0.1)
    if isinstance(beats, str):
        how = f"at cycle starts only: {beats}"
        beats_or_none = None
    else:
        how = f"{SAMPLES_PER_BEAT} samples per wingbeat, replayed from the logged state and inputs"
        beats_or_none = beats
    return [
        trajectory_3d(ln, out / "fig7_01_trajectory.png", "Fig. 7.1 desired and actual trajectory, " + nt),
        positions(ln, out / "fig7_02_position.png", "Fig. 7.2 position, " + nt),
        attitude(ln, out / "fig7_03_attitude.png", "Fig. 7.3 attitude, " + nt),
        errors(ln, out / "fig7_04_errors.png", "Fig. 7.4 tracking errors, " + nt),
        velocities(ln, out / "fig7_05_velocities.png", "Fig. 7.5 velocities, " + nt),
        inputs(ln, out / "fig7_06_inputs.png", "Fig. 7.6 control inputs, " + nt),
        magnified(
            ln, out / "fig7_07_inputs_magnified.png", f"Fig. 7.7 uRW, aRW1 around t = {cn:.4g} s, " + nt, cn
        ),
        magnified_pitch(
            ln,
            out / "fig7_08_pitch_magnified.png",
            f"Fig. 7.8 pitch theta and pitch rate q around t = {c8:.4g} s ({how}), " + nt,
            c8,
            0.1,
            beats_or_none,
        ),
        positions(lp, out / "fig7_09_position.png", "Fig. 7.9 position, " + pt),
        attitude(lp, out / "fig7_10_attitude.png", "Fig. 7.10 attitude, " + pt),
        errors(lp, out / "fig7_11_errors.png", "Fig. 7.11 tracking errors, " + pt),
        inputs(lp, out / "fig7_12_inputs.png", "Fig. 7.12 control inputs, " + pt),
        magnified(
            lp, out / "fig7_13_inputs_magnified.png", f"Fig. 7.13 uRW, aRW1 around t = {cp:.4g} s, " + pt, cp
        ),
    ]
