"""Figures 7.1–7.13 of the thesis from closed-loop flights (matplotlib, PNG).

Nominal case: Fig. 7.1 (3-D trajectory), 7.2 (positions), 7.3 (attitude),
7.4 (tracking errors), 7.5 (velocities), 7.6 (inputs), 7.7 (magnified uRW, aRW1
around t = 20 s), 7.8 (magnified pitch around t = 20 s). Perturbed case: 7.9
(positions), 7.10 (attitude), 7.11 (errors), 7.12 (inputs), 7.13 (magnified).
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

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


def magnified_pitch(
    log: dict[str, np.ndarray], path: Path, title: str, center_s: float = 20.0, half_s: float = 0.05
) -> Path:
    t = log["time_s"]
    m = (t >= center_s - half_s) & (t <= center_s + half_s)
    fig = new_figure(figsize=(6, 3))
    ax = fig.subplots()
    ax.plot(t[m], log["state"][m, 4], "o-", ms=3)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("theta at cycle starts (rad)")
    ax.grid(alpha=0.3)
    ax.set_title(textwrap.fill(title, 70), fontsize=9)
    return _save(fig, path)


def magnify_centre(time_s: np.ndarray, half_s: float = 0.05) -> float:
    """Centre (s) of the magnified windows of Figs 7.7, 7.8 and 7.13: t = 20 s as in the
    thesis (the climb's start), or the middle of a flight that ends before that window."""
    end = float(time_s[-1])
    return 20.0 if end >= 20.0 + half_s else 0.5 * end


def thesis_figures(out_dir: str | Path, **options: Any) -> list[Path]:
    """Fly the nominal and perturbed missions with `options` and write Figs 7.1–7.13."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nominal, perturbed = fly_missions(
        [{**options, "case": c, "record": True} for c in ("nominal", "perturbed")]
    )
    keys = ("fidelity", "eps", "prefilter", "measurement")
    tag = ", ".join(f"{k}={options[k]}" for k in keys if k in options)
    for case, r in (("nominal", nominal), ("perturbed", perturbed)):
        if r["updates"] == 0:
            raise InvalidConfigError(
                f"the {case} flight logged no controller update in its {r['flown_s']:.4g} s "
                "(`duration_s` must cover at least the first wingbeats), so there is nothing to plot"
            )
    ln, lp = nominal["log"], perturbed["log"]
    model = "averaged-model" if options.get("fidelity") == "averaged" else "blade-element"
    nt = f"nominal {model} simulation" + (f" ({tag})" if tag else "")
    pt = f"perturbed {model} simulation" + (f" ({tag})" if tag else "")

    cn, cp = magnify_centre(ln["time_s"]), magnify_centre(lp["time_s"])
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
            ln, out / "fig7_08_pitch_magnified.png", f"Fig. 7.8 pitch around t = {cn:.4g} s, " + nt, cn
        ),
        positions(lp, out / "fig7_09_position.png", "Fig. 7.9 position, " + pt),
        attitude(lp, out / "fig7_10_attitude.png", "Fig. 7.10 attitude, " + pt),
        errors(lp, out / "fig7_11_errors.png", "Fig. 7.11 tracking errors, " + pt),
        inputs(lp, out / "fig7_12_inputs.png", "Fig. 7.12 control inputs, " + pt),
        magnified(
            lp, out / "fig7_13_inputs_magnified.png", f"Fig. 7.13 uRW, aRW1 around t = {cp:.4g} s, " + pt, cp
        ),
    ]
