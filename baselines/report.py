"""The LQI-vs-learned benchmark report (``flapmav report``).

Sections: (a) held-out uncertainty draws on the Track task, paired with LQI,
with bootstrap confidence intervals; (b) the thesis's nominal and perturbed
mission cases (Sec. 7.1-7.2) with time histories; (c) a robustness grid over
(Δm, Δα) beyond the training range; (d) the mission with the thesis's own
prefilters; (e) a sweep of the patch width ε; and the training curve. Everything
is seeded, so the same command regenerates the same numbers, bit for bit.
"""

from __future__ import annotations

import base64
import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from baselines.evaluate import (
    AXES,
    ENSEMBLE_FILE,
    EnsemblePolicy,
    EpisodeMetrics,
    bootstrap_ci,
    load_policy,
    run_scenarios,
)
from flapmav_env.errors import InvalidConfigError
from flapmav_env.randomization import PRESETS, Randomization
from flapmav_env.render import new_figure

HELD_OUT_SEED = 30_000_000
"""Seed of the held-out draws 30000000.. (training draws from seeds seed .. seed + num_envs − 1
of its config, 10..73 for the shipped run; validation uses 900000.. and 700000.., the grid
GRID_SEED.., the ε sweep 800000..). Until session 2 it was 20261212; those draws were then used
to compare training configurations, so they are no longer held out. These have not been used
to train or to pick checkpoints, but were read for earlier candidate policies (docs/envs.md)."""

GRID_SEED = 40_000_000
"""Seed of the robustness grid's draws (until session 28 it was 700000, a validation set)."""

PER_WING_LQI = "LQI (per-wing timing)"
"""The report's name for the LQI with an update at each wing's cycle start (the mission
runner's default and the stronger baseline; docs/model.md), flown beside the LQI of the
residual policy's own timing when the two differ."""


@dataclass(frozen=True)
class ReportConfig:
    held_out_draws: int = 200
    held_out_duration_s: float | None = None
    """Episode length of the held-out draws; None = the task's own."""
    grid_points: int = 7
    grid_draws: int = 4
    grid_duration_s: float | None = None
    mass_range: tuple[float, float] = (-0.45, 0.45)
    alpha_range: tuple[float, float] = (-0.3, 0.3)
    mission_draws: int = 16
    eps_values: tuple[float, ...] = (0.05, 0.075, 0.1, 0.15, 0.2)
    mission_duration_s: float = 120.0
    quick: bool = False
    """Short episodes and few draws (smoke tests)."""

    def __post_init__(self) -> None:
        # (The upper bounds keep a typo from a days-long run or an allocation failure.)
        for name, option, low, high in (
            ("held_out_draws", "--draws", 1, 100_000),
            ("grid_points", "--grid", 2, 50),
            ("grid_draws", None, 1, 10_000),
            ("mission_draws", "--mission-draws", 1, 100_000),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                flag = f" ({option})" if option else ""
                raise InvalidConfigError(f"`{name}`{flag} must be an integer in [{low}, {high}]; got {v!r}")

    def effective(self) -> ReportConfig:
        if not self.quick:
            return self
        return replace(
            self,
            held_out_duration_s=1.0,
            grid_points=min(self.grid_points, 2),
            grid_draws=1,
            grid_duration_s=0.5,
            mission_draws=min(self.mission_draws, 2),
            eps_values=(0.05, 0.2),
            mission_duration_s=2.0,
        )


def _summary(m: EpisodeMetrics, seed: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "episodes": len(m.crashed),
        "crash_rate": float(m.crashed.mean()),
        "crash_rate_ci95": bootstrap_ci(m.crashed.astype(float), seed),
        "mean_rms_position_m": float(m.rms_position.mean()),
        "mean_rms_position_ci95": bootstrap_ci(m.rms_position, seed + 1),
        "mean_effort": float(m.effort.mean()),
        "mean_saturation_fraction": float(m.saturation_fraction.mean()),
    }
    for k, a in enumerate(AXES):
        out[f"mean_rms_{a}"] = float(m.rms_error[:, k].mean())
        out[f"mean_rms_{a}_ci95"] = bootstrap_ci(m.rms_error[:, k], seed + 2 + k)
        out[f"mean_max_{a}"] = float(m.max_error[:, k].mean())
    # (Seeds after the ones above, so adding these left every earlier interval unchanged.)
    for k, a in enumerate(AXES):
        out[f"mean_max_{a}_ci95"] = bootstrap_ci(m.max_error[:, k], seed + 6 + k)
    out["mean_effort_ci95"] = bootstrap_ci(m.effort, seed + 10)
    out["mean_saturation_fraction_ci95"] = bootstrap_ci(m.saturation_fraction, seed + 11)
    return out


def _paired(learned: EpisodeMetrics, lqi: EpisodeMetrics, seed: int) -> dict[str, Any]:
    d = learned.rms_position - lqi.rms_position
    rel = 1.0 - learned.rms_position.mean() / lqi.rms_position.mean()
    both = ~learned.crashed & ~lqi.crashed
    rel_both = (
        1.0 - learned.rms_position[both].mean() / lqi.rms_position[both].mean()
        if both.any()
        else float("nan")
    )
    # The reduction's interval: a paired bootstrap over draws of 1 − mean(learned)/mean(LQI).
    rng = np.random.default_rng(seed + 1000)  # (apart from every other interval's seed)
    idx = rng.integers(0, len(d), (2000, len(d)))
    ratios = 1.0 - learned.rms_position[idx].mean(axis=1) / lqi.rms_position[idx].mean(axis=1)
    lo, hi = np.quantile(ratios, [0.025, 0.975])
    phi_l, phi_q = learned.rms_error[both, 3], lqi.rms_error[both, 3]
    return {
        "rms_position_reduction": float(rel),
        "rms_position_reduction_ci95": (float(lo), float(hi)),
        "rms_position_reduction_below_30pct_fraction": float((ratios < 0.30).mean()),
        "lqi_rms_phi_both_survive_rad": float(phi_q.mean()) if both.any() else float("nan"),
        "learned_rms_phi_both_survive_rad": float(phi_l.mean()) if both.any() else float("nan"),
        "lqi_median_rms_phi_both_survive_rad": float(np.median(phi_q)) if both.any() else float("nan"),
        "learned_median_rms_phi_both_survive_rad": float(np.median(phi_l)) if both.any() else float("nan"),
        "rms_phi_worse_fraction_both_survive": float((phi_l > phi_q).mean()) if both.any() else float("nan"),
        "both_survive": int(both.sum()),
        "rms_position_reduction_both_survive": float(rel_both),
        "lqi_rms_position_both_survive_m": float(lqi.rms_position[both].mean())
        if both.any()
        else float("nan"),
        "learned_rms_position_both_survive_m": float(learned.rms_position[both].mean())
        if both.any()
        else float("nan"),
        "mean_rms_position_difference_m": float(d.mean()),
        "mean_rms_position_difference_ci95": bootstrap_ci(d, seed),
        "learned_crashes_where_lqi_survives": int((learned.crashed & ~lqi.crashed).sum()),
        "lqi_crashes_where_learned_survives": int((lqi.crashed & ~learned.crashed).sum()),
    }


def _history_figure(hists: dict[str, dict[str, np.ndarray]], path: Path, title: str) -> Path:
    fig = new_figure(figsize=(8, 9))
    axes = fig.subplots(4, 1, sharex=True)
    styles = {"LQI": "-", "LQI + residual": "--", PER_WING_LQI: "-.", "direct": ":"}
    for name, h in hists.items():
        t, s, r, u = h["time_s"], h["state"], h["reference"], h["inputs"]
        ls = styles.get(name, "-")
        for k, a in enumerate("xyz"):
            axes[0].plot(t, s[:, k], f"C{k}{ls}", lw=1, label=f"{a} {name}")
            axes[1].plot(t, s[:, k] - r[:, k], f"C{k}{ls}", lw=1, label=f"e_{a} {name}")
        axes[2].plot(t, s[:, 4], f"C3{ls}", lw=1, label=f"theta {name}")
        axes[2].plot(t, s[:, 3] - r[:, 3], f"C4{ls}", lw=1, label=f"e_phi {name}")
        axes[3].plot(t, u[:, 0], f"C0{ls}", lw=0.8, label=f"uRW {name}")
        axes[3].plot(t, u[:, 2], f"C1{ls}", lw=0.8, label=f"aRW1 {name}")
        axes[3].plot(t, u[:, 4], f"C2{ls}", lw=0.8, label=f"aRW2 {name}")
    # Scale the attitude panel to the closed-loop policies: a direct policy that
    # tumbles at once would otherwise flatten every other trace.
    att = [
        np.abs(np.r_[h["state"][:, 4], h["state"][:, 3] - h["reference"][:, 3]]).max()
        for n, h in hists.items()
        if n != "direct"
    ]
    if att and np.isfinite(max(att)):
        lim = 1.2 * max(max(att), 1e-3)
        axes[2].set_ylim(-lim, lim)
    if hists:
        first = next(iter(hists.values()))
        for k in range(3):
            axes[0].plot(first["time_s"], first["reference"][:, k], "k:", lw=0.8)
    for ax, lab in zip(axes, ["position (m)", "tracking error (m)", "attitude (rad)", "inputs"], strict=True):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def _grid_figure(grid: dict[str, Any], path: Path) -> Path:
    names = list(grid["policies"])
    fig = new_figure(figsize=(4.2 * len(names), 7))
    axes = fig.subplots(2, len(names), squeeze=False)
    dm, da = np.array(grid["mass_offsets"]), np.array(grid["alpha_offsets"])
    for j, name in enumerate(names):
        succ = np.array(grid["policies"][name]["success"])
        err = np.array(grid["policies"][name]["rms_position_m"])
        # (Success on a fixed 0-1 scale, so that the panels compare and a policy that
        # fails everywhere does not get a degenerate colour bar.)
        for i, (data, lab, cmap, vlim) in enumerate(
            [
                (succ, "success rate", "RdYlGn", (0.0, 1.0)),
                (err, "mean RMS position error (m)", "viridis", None),
            ]
        ):
            ax = axes[i, j]
            im = ax.imshow(
                data,
                origin="lower",
                cmap=cmap,
                vmin=None if vlim is None else vlim[0],
                vmax=None if vlim is None else vlim[1],
                aspect="auto",
                extent=[da[0] * 100, da[-1] * 100, dm[0] * 100, dm[-1] * 100],
            )
            ax.set_title(f"{name}: {lab}", fontsize=8)
            ax.set_xlabel("Δα (%)")
            ax.set_ylabel("Δm (%)")
            ax.axhline(-30, color="w", lw=0.6, ls="--")
            ax.axhline(30, color="w", lw=0.6, ls="--")
            ax.axvline(-20, color="w", lw=0.6, ls="--")
            ax.axvline(20, color="w", lw=0.6, ls="--")
            fig.colorbar(im, ax=ax)
    fig.suptitle("Robustness map (dashed: training range)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def _training_figure(policy_dir: Path, path: Path) -> Path | None:
    csv = _eval_csv(policy_dir)
    if not csv.exists():
        return None
    data = np.genfromtxt(csv, delimiter=",", names=True)
    data = np.atleast_1d(data)
    fig = new_figure(figsize=(9, 3.2))
    axes = fig.subplots(1, 2)
    axes[0].plot(data["timesteps"], data["mean_rms_position_m"], "o-", label="LQI + residual")
    axes[0].plot(data["timesteps"], data["lqi_mean_rms_position_m"], "k--", label="LQI")
    axes[0].set_ylabel("validation mean RMS position error (m)")
    axes[1].plot(data["timesteps"], data["crash_rate"], "o-", label="LQI + residual")
    axes[1].plot(data["timesteps"], data["lqi_crash_rate"], "k--", label="LQI")
    axes[1].set_ylabel("validation crash rate")
    for ax in axes:
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def _check_control(path: str | Path, control: str, option: str) -> None:
    """The report's columns are named by control mode: refuse a policy of the other mode."""
    cfg = Path(path) / "config.json"
    if not cfg.is_file():
        raise InvalidConfigError(
            f"{option} {str(path)!r} is not a policy directory (no config.json); the shipped policies "
            "are in the repository's models/ (run from a clone, or pass the path)"
        )
    try:
        saved = json.loads(cfg.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InvalidConfigError(f"{option} {str(path)!r}: config.json is not readable JSON ({e})") from None
    if not isinstance(saved, dict):
        raise InvalidConfigError(f"{option} {str(path)!r}: config.json must hold a JSON object")
    if not any((Path(path) / f).is_file() for f in ("model.zip", ENSEMBLE_FILE)):
        raise InvalidConfigError(
            f"{option} {str(path)!r} holds no policy (model.zip, or {ENSEMBLE_FILE} for an ensemble)"
        )
    got = saved.get("control")
    if got != control:
        other = "--direct-policy" if control == "residual" else "--policy"
        raise InvalidConfigError(
            f"{option} must be a control='{control}' policy; {str(path)!r} is control={got!r} (pass it as {other})"
        )


def _fmt_ci(v: float, ci: tuple[float, float], scale: float = 1.0, digits: int = 2) -> str:
    return f"{v * scale:.{digits}f} [{ci[0] * scale:.{digits}f}, {ci[1] * scale:.{digits}f}]"


def _policy_kind(path: Path) -> str:
    """Which model of a run a (non-ensemble) policy directory holds: "final" (a run
    directory: its `model.zip` after all its steps), "best" (the run's validated choice),
    "checkpoint" (an ensemble member `step_N/`) or "model" (origin not recorded)."""
    if (path / "eval.csv").exists():
        return "final"
    if path.name == "best":
        return "best"
    return "checkpoint" if path.name.startswith("step_") and path.name[5:].isdigit() else "model"


def _eval_csv(policy_dir: Path) -> Path:
    """The run's validation log: in the policy's directory, or the run's above `best/`,
    `ensemble/` or a `step_N/` member."""
    here = policy_dir / "eval.csv"
    return here if here.exists() else policy_dir.parent / "eval.csv"


def build(
    policy_dir: str | Path, cfg: ReportConfig, direct_policy: str | Path | None = None, progress: bool = True
) -> dict[str, Any]:
    """Run every evaluation and return the results (no files written)."""
    c = cfg.effective()
    _check_control(policy_dir, "residual", "--policy")
    learned = load_policy(policy_dir)
    policies: dict[str, Any] = {"LQI": "lqi", "LQI + residual": learned}
    if learned.timing != "per_wing":
        policies[PER_WING_LQI] = "lqi_per_wing"
    if direct_policy is not None:
        _check_control(direct_policy, "direct", "--direct-policy")
        policies["direct"] = load_policy(direct_policy)
    res: dict[str, Any] = {"config": asdict(c), "policy": str(policy_dir)}
    if isinstance(learned, EnsemblePolicy):
        res["ensemble_members"] = [m.path.name for m in learned.members]
    else:
        res["policy_kind"] = _policy_kind(Path(policy_dir))
    train_cfg = json.loads((Path(policy_dir) / "config.json").read_text())
    res["training_config"] = train_cfg
    if direct_policy is not None and (Path(direct_policy) / "config.json").exists():
        res["direct_training_config"] = json.loads((Path(direct_policy) / "config.json").read_text())
    task = train_cfg["task"]
    # The LQI flies the residual policy's env timing (the learned policies their own).
    lqi_timing = learned.timing

    def fly(pol: Any, *args: Any, **kwargs: Any) -> EpisodeMetrics:
        if pol == "lqi_per_wing":
            pol, kwargs["timing"] = "lqi", "per_wing"
        elif pol == "lqi":
            kwargs.setdefault("timing", lqi_timing)
        return run_scenarios(pol, *args, **kwargs)

    # (a) held-out draws on the task the policy was trained for.
    held: dict[str, EpisodeMetrics] = {}
    for name, pol in policies.items():
        held[name] = fly(
            pol,
            task,
            HELD_OUT_SEED,
            c.held_out_draws,
            "default",
            progress=progress,
            duration_s=c.held_out_duration_s,
        )
    res["held_out"] = {
        "task": task,
        "seed": HELD_OUT_SEED,
        "randomize": "default",
        "summary": {n: _summary(m, 11) for n, m in held.items()},
        "paired_with_lqi": {n: _paired(m, held["LQI"], 13) for n, m in held.items() if n != "LQI"},
        **(
            {
                "paired_with_per_wing_lqi": {
                    "LQI + residual": _paired(held["LQI + residual"], held[PER_WING_LQI], 23)
                }
            }
            if PER_WING_LQI in held
            else {}
        ),
        "per_draw": {n: m.to_dict() for n, m in held.items()},
    }
    # (b) thesis cases on the mission, and (d) with the thesis prefilters.
    cases: dict[str, Any] = {}
    hist: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for case, randomize, prefilter in [
        ("nominal", None, "gentle"),
        ("perturbed", "thesis_perturbed", "gentle"),
        ("nominal, thesis prefilters", None, "thesis"),
    ]:
        cases[case] = {}
        hist[case] = {}
        for name, pol in policies.items():
            m = fly(
                pol,
                "mission",
                0,
                1,
                randomize,
                record=(0,),
                prefilter=prefilter,
                duration_s=c.mission_duration_s,
            )
            cases[case][name] = _summary(m, 17) | {
                "lost_at_s": None if not m.crashed[0] else float(m.crash_time_s[0])
            }
            hist[case][name] = m.histories[0]
    res["thesis_cases"] = cases
    # (c) robustness grid.
    dm = np.linspace(*c.mass_range, c.grid_points)
    da = np.linspace(*c.alpha_range, c.grid_points)
    grid: dict[str, Any] = {"mass_offsets": dm.tolist(), "alpha_offsets": da.tolist(), "policies": {}}
    base = replace(PRESETS["default"], mass_rel=0.0, alpha_rel=0.0)
    for name, pol in policies.items():
        succ = np.zeros((len(dm), len(da)))
        err = np.zeros((len(dm), len(da)))
        for i, m_off in enumerate(dm):
            for j, a_off in enumerate(da):
                r = replace(base, mass_scale=1.0 + float(m_off), alpha_scale=1.0 + float(a_off))
                m = fly(pol, task, GRID_SEED, c.grid_draws, r, duration_s=c.grid_duration_s)
                succ[i, j] = 1.0 - m.crashed.mean()
                err[i, j] = m.rms_position.mean()
        grid["policies"][name] = {"success": succ.tolist(), "rms_position_m": err.tolist()}
    res["robustness_grid"] = grid
    # (e) patch width sweep.
    sweep: dict[str, Any] = {}
    for eps in c.eps_values:
        r = replace(PRESETS["default"], eps_range_rad=(eps, eps))
        sweep[f"{eps:g}"] = {
            name: _summary(fly(pol, task, 800_000, c.mission_draws, r, duration_s=c.held_out_duration_s), 19)
            for name, pol in policies.items()
        }
    res["eps_sweep"] = sweep
    res["_histories"] = hist
    return res


def _change(rel: float) -> str:
    """'12.3 % lower' / '4.5 % higher' for a relative reduction."""
    return f"{100 * rel:.1f} % lower" if rel >= 0 else f"{-100 * rel:.1f} % higher"


def _ci_pct(p: dict[str, Any], key: str) -> str:
    """' [95 % interval a to b %]' of a relative reduction, if the results have it."""
    ci = p.get(f"{key}_ci95")
    return "" if ci is None else f" [95 % paired bootstrap interval {100 * ci[0]:.1f} to {100 * ci[1]:.1f} %]"


def _heading_change(learned: float, lqi: float) -> str:
    """', 123.1 % higher' for the residual's heading against the LQI's ('' if the LQI's is 0)."""
    return f", {_change(1.0 - learned / lqi)}" if lqi > 0 else ""


def _headline(res: dict[str, Any]) -> list[str]:
    s = res["held_out"]["summary"]
    p = res["held_out"]["paired_with_lqi"]["LQI + residual"]
    lqi, lrn = s["LQI"], s["LQI + residual"]
    nom = res["thesis_cases"]["nominal"]
    lines = [
        f"- Held-out draws ({lqi['episodes']}, {res['held_out']['task']} task, default randomisation, seed {res['held_out']['seed']}): "
        f"mean RMS position error LQI {lqi['mean_rms_position_m'] * 1e3:.2f} mm, LQI + residual "
        f"{lrn['mean_rms_position_m'] * 1e3:.2f} mm: **{_change(p['rms_position_reduction'])}**"
        f"{_ci_pct(p, 'rms_position_reduction')} (goal: ≥ 30 % lower).",
        (
            f"- On the {p['both_survive']} draws both survive: LQI {p['lqi_rms_position_both_survive_m'] * 1e3:.2f} mm, "
            f"LQI + residual {p['learned_rms_position_both_survive_m'] * 1e3:.2f} mm "
            f"({_change(p['rms_position_reduction_both_survive'])})."
            if p["both_survive"]
            else "- No draw survives under both policies."
        ),
    ]
    if p["both_survive"] and "lqi_rms_phi_both_survive_rad" in p:
        q_phi, l_phi = p["lqi_rms_phi_both_survive_rad"], p["learned_rms_phi_both_survive_rad"]
        lines.append(
            f"- Heading on those draws: RMS φ LQI {q_phi * 1e3:.2f} mrad (median "
            f"{p['lqi_median_rms_phi_both_survive_rad'] * 1e3:.2f}), LQI + residual {l_phi * 1e3:.2f} mrad (median "
            f"{p['learned_median_rms_phi_both_survive_rad'] * 1e3:.2f}){_heading_change(l_phi, q_phi)}; the "
            f"residual's heading is worse on {100 * p['rms_phi_worse_fraction_both_survive']:.0f} % of them."
        )
    lines.append(
        f"- Crash rate: LQI {100 * lqi['crash_rate']:.1f} %, LQI + residual {100 * lrn['crash_rate']:.1f} %; the learned "
        f"policy crashes where LQI survives in {p['learned_crashes_where_lqi_survives']} draws, and survives where LQI "
        f"crashes in {p['lqi_crashes_where_learned_survives']}."
    )
    pw = res["held_out"].get("paired_with_per_wing_lqi", {}).get("LQI + residual")
    if pw is not None:
        w = s[PER_WING_LQI]
        lines.append(
            "- Against the LQI with per-wing timing (an update at each wing's cycle start, the stronger LQI "
            "baseline; the residual's base updates once per right-wing cycle): "
            f"{w['mean_rms_position_m'] * 1e3:.2f} mm, crash rate {100 * w['crash_rate']:.1f} %; "
            f"LQI + residual {_change(pw['rms_position_reduction'])}{_ci_pct(pw, 'rms_position_reduction')}, "
            f"crashes where it survives {pw['learned_crashes_where_lqi_survives']}, survives where it crashes "
            f"{pw['lqi_crashes_where_learned_survives']}"
            + (
                f"; heading on the {pw['both_survive']} draws both fly: RMS φ "
                f"{pw['lqi_rms_phi_both_survive_rad'] * 1e3:.2f} mrad against the residual's "
                f"{pw['learned_rms_phi_both_survive_rad'] * 1e3:.2f}."
                if pw["both_survive"] and "lqi_rms_phi_both_survive_rad" in pw
                else "."
            )
        )
    heading = (
        f"; RMS heading LQI {nom['LQI']['mean_rms_phi'] * 1e3:.2f} mrad, LQI + residual "
        f"{nom['LQI + residual']['mean_rms_phi'] * 1e3:.2f} mrad"
        if "mean_rms_phi" in nom["LQI"]
        else ""
    )
    lines.append(
        f"- Thesis nominal mission (gentle prefilters, one flight): RMS position LQI {_flight(nom['LQI'])}, "
        f"LQI + residual {_flight(nom['LQI + residual'])}{heading}."
    )
    return lines


def _flight(s: dict[str, Any]) -> str:
    """RMS position of one flight, and when it was lost if it was (its RMS then covers only the flown part)."""
    rms = f"{s['mean_rms_position_m'] * 1e3:.2f} mm"
    if s["lost_at_s"] is None:
        return rms
    return f"**lost at {s['lost_at_s']:.2f} s** ({rms} until then)"


def c_grid_draws(res: dict[str, Any]) -> int:
    return int(res["config"]["grid_draws"])


def _markdown(res: dict[str, Any], figs: dict[str, str]) -> str:
    lines = ["# flapmav benchmark: thesis LQI vs LQI + learned residual", ""]
    if res["config"].get("quick"):
        c = res["config"]
        lines += [
            f"**A `--quick` smoke run, not a result**: held-out episodes {c['held_out_duration_s']} s, "
            f"mission {c['mission_duration_s']} s, {c['grid_points']}×{c['grid_points']} grid of "
            f"{c['grid_draws']} draw(s), {c['mission_draws']} draw(s) per ε value.",
            "",
        ]
    lines += ["## Headline", "", *_headline(res), ""]
    tc = res["training_config"]
    rule = (
        "the evaluation with the lowest validation RMS among those that lose no validation draw the LQI flies"
        if tc.get("selection") == "no_new_crashes"
        else "the checkpoint that scored best on the validation draws"
    )
    kind = res.get("policy_kind", "best")
    if kind == "final":
        rule = "the run's final model (its `model.zip` after all its steps, not the validated `best/`)"
    elif kind == "checkpoint":
        rule = f"the run's checkpoint at {int(Path(res['policy']).name[5:]):,} steps"
    elif kind == "model":
        rule = "the model in that directory, whose place in its run is not recorded"
    if "ensemble_members" in res:
        names = res["ensemble_members"]
        if all(m.startswith("step_") and m[5:].isdigit() for m in names):
            steps = ", ".join(f"{int(m[5:]):,}" for m in names)
            rule = f"the mean action of the run's checkpoints at {steps} steps (a checkpoint ensemble)"
        else:
            rule = f"the mean action of the ensemble {', '.join(names)}"
    lines += [
        f"Policy: `{res['policy']}` ({tc['algo'].upper()}, {tc['control']} on the {tc['task']} task, randomisation "
        f"`{tc['randomize']}`, a run configured for {tc['total_timesteps']:,} steps (SB3 rounds up to whole rollouts), seed {tc['seed']}; the policy is {rule}"
        + (", see the training curve)." if "training" in figs else ")."),
        "",
        "## (a) Held-out uncertainty draws",
        "",
        f"Task `{res['held_out']['task']}` (the policy's training task), default randomisation (m ± 30 %, α ± 20 %, "
        "CL/CD ± 10 %, ε ∈ [0.05, 0.15], small initial offsets), seeds never used in training or to pick checkpoints "
        "(they were read for earlier candidate policies, docs/envs.md). Means with 95 % bootstrap intervals.",
        "",
        "| policy | crash rate (%) | RMS pos (mm) | RMS x (mm) | RMS y (mm) | RMS z (mm) | RMS φ (mrad) | effort | saturated (%) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in res["held_out"]["summary"].items():
        lines.append(
            f"| {name} | {_fmt_ci(s['crash_rate'], s['crash_rate_ci95'], 100, 1)} | "
            f"{_fmt_ci(s['mean_rms_position_m'], s['mean_rms_position_ci95'], 1e3)} | "
            + " | ".join(_fmt_ci(s[f"mean_rms_{a}"], s[f"mean_rms_{a}_ci95"], 1e3) for a in AXES)
            + f" | {s['mean_effort']:.4f} | {100 * s['mean_saturation_fraction']:.2f} |"
        )
    lines += [
        "",
        "Maximum tracking error per axis (each episode's max |e| until its end or crash, mean over draws), control "
        "effort (mean |input − trim|) and time at the input limits, with 95 % bootstrap intervals:",
        "",
        "| policy | max x (mm) | max y (mm) | max z (mm) | max φ (mrad) | effort | saturated (%) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, s in res["held_out"]["summary"].items():
        lines.append(
            f"| {name} | "
            + " | ".join(_fmt_ci(s[f"mean_max_{a}"], s[f"mean_max_{a}_ci95"], 1e3) for a in AXES)
            + f" | {_fmt_ci(s['mean_effort'], s['mean_effort_ci95'], 1.0, 4)}"
            + f" | {_fmt_ci(s['mean_saturation_fraction'], s['mean_saturation_fraction_ci95'], 100, 2)} |"
        )
    lines += ["", "Paired with LQI on the same draws:", ""]
    for name, p in res["held_out"]["paired_with_lqi"].items():
        lines.append(
            f"- {name}: RMS position change {_fmt_ci(p['mean_rms_position_difference_m'], p['mean_rms_position_difference_ci95'], 1e3)} mm "
            f"({_change(p['rms_position_reduction'])}); crashes where LQI survives: "
            f"{p['learned_crashes_where_lqi_survives']}; survives where LQI crashes: {p['lqi_crashes_where_learned_survives']}."
        )
    if "direct" in res["held_out"]["summary"]:
        dc = res.get("direct_training_config", {})
        steps = f"{dc['total_timesteps']:,} steps" if "total_timesteps" in dc else "its own run"
        crash = 100 * res["held_out"]["summary"]["direct"]["crash_rate"]
        lines += [
            "",
            f"`direct` is a reference for the task without the LQI base, not a tuned competitor: "
            f"{dc.get('algo', 'the algorithm').upper()} on the six inputs directly ({steps}, with its own "
            f"reward and training settings; `direct_training_config` in results.json). It crashes in "
            f"{crash:.1f} % of the draws, so its RMS figures cover only the flown part of those episodes.",
        ]
    lines += ["", "## (b) Thesis cases (Sec. 7.1-7.2) and (d) the thesis's own prefilters", ""]
    lines += [
        "| case | policy | outcome | RMS pos (mm) | RMS φ (mrad) | effort | saturated (%) |",
        "|---|---|---|---|---|---|---|",
    ]
    for case, by in res["thesis_cases"].items():
        for name, s in by.items():
            lost = s["lost_at_s"] is not None
            outcome = f"**lost at {s['lost_at_s']:.2f} s**" if lost else "completed"
            until = " until lost" if lost else ""
            lines.append(
                f"| {case} | {name} | {outcome} | {s['mean_rms_position_m'] * 1e3:.2f}{until} | "
                f"{s['mean_rms_phi'] * 1e3:.2f}{until} | "
                f"{s['mean_effort']:.4f} | {100 * s['mean_saturation_fraction']:.2f} |"
            )
    for key in ("hist_nominal", "hist_perturbed", "hist_thesis"):
        if key in figs:
            lines += ["", f"![{key}]({figs[key]})"]
    lines += ["", "## (c) Robustness map over (Δm, Δα)", ""]
    lines += [
        f"Task `{res['held_out']['task']}`, {c_grid_draws(res)} draws per cell, other parameters randomised as in training; dashed lines: training range.",
        "",
    ]
    if "grid" in figs:
        lines += [f"![robustness]({figs['grid']})", ""]
    lines += [
        "## (e) Patch width ε",
        "",
        f"Task `{res['held_out']['task']}` (the policy's training task), default randomisation with ε fixed, "
        f"{res['config']['mission_draws']} draws per ε value (seeds from 800000).",
        "",
        "| ε (rad) | policy | crash rate (%) | RMS pos (mm) |",
        "|---|---|---|---|",
    ]
    for eps, by in res["eps_sweep"].items():
        for name, s in by.items():
            lines.append(
                f"| {eps} | {name} | {100 * s['crash_rate']:.1f} | {s['mean_rms_position_m'] * 1e3:.2f} |"
            )
    if "training" in figs:
        lines += ["", "## Training curve", "", f"![training]({figs['training']})"]
    lines += ["", "All numbers: `results.json`. Regenerate with the command in the README.", ""]
    return "\n".join(lines)


def _html(md: str, out: Path) -> str:
    """A self-contained HTML page: the Markdown rendered minimally, PNGs inlined."""
    import html

    body: list[str] = []
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if set("".join(cells)) <= set("-: "):
                continue
            tag = "th" if not in_table else "td"
            if not in_table:
                body.append("<table>")
                in_table = True
            body.append("<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("!["):
            src = line[line.index("(") + 1 : -1]
            data = base64.b64encode((out / src).read_bytes()).decode()
            body.append(f'<img src="data:image/png;base64,{data}" style="max-width:100%">')
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("- "):
            body.append(f"<li>{html.escape(line[2:]).replace('**', '')}</li>")
        elif line.strip():
            body.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        body.append("</table>")
    style = "body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}"
    return f"<!doctype html><html><head><meta charset='utf-8'><title>flapmav report</title><style>{style}</style></head><body>{''.join(body)}</body></html>"


def write_report(
    policy_dir: str | Path,
    out_dir: str | Path,
    cfg: ReportConfig | None = None,
    direct_policy: str | Path | None = None,
) -> list[Path]:
    """Evaluate and write ``report.md``, ``report.html``, ``results.json`` and figures."""
    cfg = cfg or ReportConfig()
    out = Path(out_dir)
    # The policies are checked before anything is created (a bad path leaves no empty --out).
    _check_control(policy_dir, "residual", "--policy")
    if direct_policy is not None:
        _check_control(direct_policy, "direct", "--direct-policy")
    if out.exists() and not out.is_dir():
        raise InvalidConfigError(f"--out {str(out)!r} exists and is not a directory")
    try:
        (out / "figures").mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InvalidConfigError(
            f"--out {str(out)!r}: cannot create the output directory ({e.strerror})"
        ) from None
    res = build(policy_dir, cfg, direct_policy)
    hist = res.pop("_histories")
    figs: dict[str, str] = {}
    for key, case in [
        ("hist_nominal", "nominal"),
        ("hist_perturbed", "perturbed"),
        ("hist_thesis", "nominal, thesis prefilters"),
    ]:
        p = _history_figure(
            hist[case], out / "figures" / f"{key}.png", f"Mission, {case} (truth model, ε = 0.1)"
        )
        figs[key] = str(p.relative_to(out))
    figs["grid"] = str(
        _grid_figure(res["robustness_grid"], out / "figures" / "robustness.png").relative_to(out)
    )
    tf = _training_figure(Path(policy_dir), out / "figures" / "training.png")
    if tf is not None:
        figs["training"] = str(tf.relative_to(out))
    (out / "results.json").write_text(json.dumps(res, indent=1, sort_keys=True))
    md = _markdown(res, figs)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(_html(md, out))
    return [out / "report.md", out / "report.html", out / "results.json", *[out / f for f in figs.values()]]


def headline_numbers(res: dict[str, Any]) -> dict[str, float]:
    """The numbers a test re-derives from a saved ``results.json``."""
    s = res["held_out"]["summary"]
    return {
        "lqi_rms_position_m": s["LQI"]["mean_rms_position_m"],
        "learned_rms_position_m": s["LQI + residual"]["mean_rms_position_m"],
        "lqi_crash_rate": s["LQI"]["crash_rate"],
        "learned_crash_rate": s["LQI + residual"]["crash_rate"],
    }


__all__ = ["HELD_OUT_SEED", "Randomization", "ReportConfig", "build", "headline_numbers", "write_report"]
