"""The ``flapmav`` command line: one entry point, one subcommand per job.

``demo`` (the hover trim and a short open-loop flight), ``mission`` (the chapter-7
mission with the thesis controller, a table or ``--json``), ``figures`` (Figs.
7.1-7.13), ``train`` (stable-baselines3 on the envs), ``report`` (LQI vs learned) and
``bench`` (throughput). Also ``python -m flapmav_env``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flapmav_env import TRIM_INPUTS, Batch, VehicleParams, cycle_average, hover_limit_cycle
from flapmav_env.errors import InvalidConfigError, InvalidInputError, InvalidParameterError


def _demo(args: argparse.Namespace) -> int:
    # Every option is checked before the first line is printed.
    if not (math.isfinite(args.seconds) and 0.0 < args.seconds <= 1e4):
        raise InvalidConfigError(f"--seconds must be finite and in (0, 1e4] s, got {args.seconds:g}")
    p = VehicleParams(patch_width_rad=args.eps)
    batch = Batch(p, num_vehicles=2, steps_per_beat=args.steps, integrator=args.integrator)
    p0 = p.replace(patch_width_rad=0.0)
    w = p.omega_star_rad_s()
    print("flapmav demo: nominal vehicle (Table 7.1 + docs/model.md defaults)")
    print(f"  CL(45 deg) = {p.lift_coefficient():.6f}   CD(45 deg) = {p.drag_coefficient():.6f}")
    print(f"  kL = {p.k_lift():.6e} kg m   kD = {p.k_drag():.6e} kg m")
    print(f"  I_A = {p.area_moment_m4() * 1e12:.1f} mm^4")
    print(f"  x_cp = {p.x_cp_m() * 1e3:.4f} mm   y_cp = {p.y_cp_m() * 1e3:.4f} mm")
    print(f"  hover frequency omega* = {p.omega_star_hz():.4f} Hz ({w:.4f} rad/s; thesis 240.9937 Hz)")
    print("\nHover trim (a1 = a2 = 0.5, u = 0, omega0 = omega*):")
    for params, label in [(p0, "eps = 0   "), (p, f"eps = {args.eps:<4g}")]:
        fx = sum(cycle_average(params, wing, 0.5, 0.5, 0.0, w)[0] for wing in ("right", "left"))
        print(f"  {label}: cycle-averaged lift / weight = {fx / p.weight_n():.12f}")
    x0 = hover_limit_cycle(p)
    print(f"\nHover limit cycle at lambda = 0 (eps = {args.eps:g}):")
    names = ["x", "z", "theta", "w", "q"]
    idx = [0, 2, 4, 8, 10]
    print("  " + "   ".join(f"{n} = {x0[i]: .4e}" for n, i in zip(names, idx, strict=True)))
    print(
        f"\nOpen-loop flight at trim for {args.seconds:g} s (truth model, {batch.integrator}, "
        f"{batch.steps_per_beat} steps/beat):"
    )
    batch.reset(np.stack([x0, np.zeros(12)]))
    batch.set_inputs(np.tile(np.array(TRIM_INPUTS), (2, 1)))
    t0 = time.perf_counter()
    batch.advance(args.seconds)
    elapsed = time.perf_counter() - t0
    beats = batch.wing_cycles[:, 0]
    for label, x, n in zip(["from the limit cycle", "from rest          "], batch.states, beats, strict=True):
        drift_mm = 1e3 * float(np.linalg.norm(x[:3]))
        print(
            f"  {label}: {int(n)} wingbeats, |position| = {drift_mm:8.3f} mm, "
            f"pitch = {x[4]: .4f} rad, q = {x[10]: .3f} rad/s"
        )
    print(f"  ({int(beats.sum())} wingbeats simulated in {elapsed * 1e3:.1f} ms)")

    # Say what these flights show: open loop, hover is unstable, so even the limit cycle
    # drifts off given time (a few seconds), and from rest the pitch grows from the start.
    def outcome(x: np.ndarray) -> str:
        tilt_rad, drift_mm = float(abs(x[4])), 1e3 * float(np.linalg.norm(x[:3]))
        if tilt_rad > 1.0:
            return f"has tipped over ({tilt_rad:.2f} rad, {drift_mm:.0f} mm off)"
        if tilt_rad < 0.05 and drift_mm < 10.0:
            return f"stays near hover (within {drift_mm:.2g} mm)"
        return f"drifts off and pitches away ({drift_mm:.0f} mm, {tilt_rad:.2f} rad)"

    print(
        f"\nOpen loop for {args.seconds:g} s: started on the limit cycle the vehicle "
        f"{outcome(batch.states[0])}; from rest it {outcome(batch.states[1])}."
    )
    return 0


def _flight_options(args: argparse.Namespace) -> dict[str, object]:
    return {
        "fidelity": args.fidelity,
        "eps": args.eps,
        "prefilter": args.prefilter,
        "measurement": args.measurement,
        "timing": args.timing,
        "y_law": args.y_law,
        "steps_per_beat": args.steps,
        "integrator": args.integrator,
        "duration_s": args.duration,
    }


SCHEDULE_HELP = (
    "JSON file of the commanded waypoints, replacing the thesis mission table: a list of "
    "[time_s, [x_d, y_d, z_d, phi_d]] points (s; m, m, m with x up; rad), the first at "
    "time 0 and times increasing, each command held from its time on, e.g. "
    "[[0, [0, 0, 0, 0]], [2, [0.1, 0, 0, 0]], [6, [0.1, 0.2, 0, 0]]]; the flight still "
    "lasts --duration"
)


def _load_schedule(path: str) -> list[object]:
    """`--schedule FILE`: the JSON list of points (their values are checked by the flight)."""
    try:
        loaded = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InvalidConfigError(f"--schedule {path!r} is not a readable JSON file: {e}") from None
    if not isinstance(loaded, list) or not loaded:
        got = "an empty list" if loaded == [] else f"a {type(loaded).__name__}"
        raise InvalidConfigError(
            f"--schedule {path!r} must hold a non-empty list of [time_s, [x_d, y_d, z_d, phi_d]] "
            f"points, got {got}"
        )
    for i, point in enumerate(loaded):
        ok = (
            isinstance(point, list)
            and len(point) == 2
            and _is_number(point[0])
            and isinstance(point[1], list)
            and len(point[1]) == 4
            and all(_is_number(v) for v in point[1])
        )
        if not ok:
            raise InvalidConfigError(
                f"--schedule {path!r}: point {i} must be [time_s, [x_d, y_d, z_d, phi_d]] (numbers), "
                f"got {json.dumps(point)}"
            )
    return loaded


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _mission(args: argparse.Namespace) -> int:
    from flapmav_env.errors import FlapMAVError
    from flapmav_env.mission import fly_missions, format_table, jsonable, summary

    cases = ["nominal", "perturbed"] if args.case == "both" else [args.case]
    opts = _flight_options(args)
    if args.schedule is not None:
        opts["schedule"] = _load_schedule(args.schedule)
    t0 = time.perf_counter()
    try:
        results = fly_missions([{**opts, "case": c, "record": False} for c in cases])
    except FlapMAVError as e:
        # The schedule's own checks (first point at 0, increasing times, ranges): name
        # the file rather than the flight list the CLI built.
        message = str(e).split(": ", 1)[-1] if str(e).startswith("flights[") else str(e)
        if args.schedule is None or "schedule" not in message:
            raise
        raise InvalidConfigError(f"--schedule {args.schedule!r}: {message}") from None
    elapsed = time.perf_counter() - t0
    if args.json:
        out = {c: summary(r) for c, r in zip(cases, results, strict=True)}
        print(json.dumps(jsonable(out), indent=2, allow_nan=False))
        return 0
    what = "thesis mission" if args.schedule is None else f"schedule {args.schedule}"
    print(
        f"{what}, {args.duration:g} s: fidelity={args.fidelity}, eps={args.eps:g}, "
        f"prefilter={args.prefilter}, measurement={args.measurement}, "
        f"timing={args.timing}, y_law={args.y_law}"
    )
    print(
        format_table(
            [(f"{c} (carrier {r['carrier_hz']:.2f} Hz)", r) for c, r in zip(cases, results, strict=True)]
        )
    )
    for c, r in zip(cases, results, strict=True):
        lo, hi, mean = r["input_min"], r["input_max"], r["input_mean"]
        if r["updates"] == 0:
            print(f"  {c}: no controller update in {r['flown_s']:.4g} s of flight")
            continue
        print(
            f"  {c}: inputs uRW [{lo[0]:.3f}, {hi[0]:.3f}] mean {mean[0]:.3f}; "
            f"aRW1 [{lo[2]:.3f}, {hi[2]:.3f}] mean {mean[2]:.3f}; "
            f"saturated {100 * r['saturation_fraction']:.2f} % of updates"
        )
    print(f"({len(cases)} flights in {elapsed:.2f} s)")
    return 0


def writable_dir(out: str | Path) -> None:
    """Create the output directory `out`, or say clearly why it cannot be."""
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InvalidConfigError(
            f"--out {str(out)!r}: cannot create the output directory ({e.strerror})"
        ) from None
    if not os.access(out, os.W_OK):
        raise InvalidConfigError(f"--out {str(out)!r}: the output directory is not writable")


def _figures(args: argparse.Namespace) -> int:
    from flapmav_env.figures import fly_figure_flights, write_figures

    opts = _flight_options(args)
    # Flown first: options the flights refuse leave no --out directory behind.
    nominal, perturbed = fly_figure_flights(**opts)
    writable_dir(args.out)
    for path in write_figures(args.out, nominal, perturbed, **opts):
        print(path)
    for case, r in (("nominal", nominal), ("perturbed", perturbed)):
        if r["lost"]:
            print(
                f"note: the {case} flight was lost at {r['lost_at_s']:.2f} s ({r['lost_reason']}); "
                "its figures end there"
            )
    return 0


def _need_training_extra(command: str) -> None:
    """`train` and `report` need torch and SB3, which the base install leaves out."""
    import importlib.util

    missing = [m for m in ("torch", "stable_baselines3") if importlib.util.find_spec(m) is None]
    if missing:
        raise InvalidConfigError(
            f"`flapmav {command}` needs {' and '.join(missing)}: "
            "pip install '.[train]' in the source tree (or make setup)"
        )


def _config_path(name: str) -> Path:
    """`--config` as given, else one of the training configs installed with the package."""
    import train

    p = Path(name)
    if p.is_file():
        return p
    shipped = Path(train.__file__).parent / p.name
    # Only a bare name, or the repository's own `train/NAME`, falls back to the shipped
    # file: any other path that does not exist is a mistake, not a request for it.
    if (p.name == name or p.parent == Path("train")) and shipped.is_file():
        return shipped
    names = sorted(f.name for f in shipped.parent.glob("configs_*.json"))
    raise InvalidConfigError(
        f"--config {name!r} not found (a bare name also finds the shipped configs: {', '.join(names)})"
    )


def _json_object(path: Path, what: str) -> dict[str, object]:
    try:
        loaded = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InvalidConfigError(f"{what} {str(path)!r} is not a readable JSON file: {e}") from None
    if not isinstance(loaded, dict):
        raise InvalidConfigError(
            f"{what} {str(path)!r} must hold a JSON object of options, got {type(loaded).__name__}"
        )
    return loaded


def _ensemble_steps(text: str) -> list[int]:
    """`--ensemble-steps`: "none" or comma-separated step counts."""
    if text.strip().lower() == "none":
        return []
    try:
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'none' or comma-separated step counts, got {text!r}"
        ) from None


def _train(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _need_training_extra("train")
    from train.run import TrainConfig, run_config_path, train

    overrides: dict[str, object] = {}
    if args.resume is not None and not any(Path(c).is_file() for c in (args.resume, args.resume + ".zip")):
        raise InvalidConfigError(f"--resume {args.resume!r}: no such checkpoint file")
    if args.config:
        overrides.update(_json_object(_config_path(args.config), "--config"))
    elif args.resume is not None:
        # A resumed run continues with its own options: the run directory's config.
        found = run_config_path(Path(args.out), Path(args.resume))
        if found is None:
            raise InvalidConfigError(
                f"--resume without --config: no config.json in --out {str(Path(args.out).resolve())!r} "
                f"nor in the checkpoint's run directory ({str(Path(args.resume).resolve().parent)!r}); "
                "pass the run's config with --config"
            )
        overrides.update(_json_object(found, "the run's config"))
        # Its ensemble was built from the first run's checkpoints; a resumed run saves
        # only its own, so it builds one only if a --config asks for those steps.
        overrides["ensemble_steps"] = []
    # On resume --total-timesteps counts the steps to add (without it the run goes on
    # to its configured total).
    keys = [
        "algo",
        "task",
        "control",
        "randomize",
        "num_envs",
        "n_steps",
        "batch_size",
        "seed",
        "ensemble_steps",
    ]
    if args.resume is None:
        keys.append("total_timesteps")
    for key in keys:
        v = getattr(args, key)
        if v is not None:
            overrides[key] = v
    cfg = TrainConfig.from_dict(overrides)
    # (train() makes --out itself, once the algorithm and the envs have accepted the config.)
    what = f"{cfg.algo} ({cfg.control}, {cfg.task} task, randomisation {cfg.randomize}, {cfg.num_envs} envs)"
    if args.resume is None:
        start = f"training {what} for {cfg.total_timesteps:,} steps -> {args.out}"
    else:
        start = f"resuming {what} from {args.resume} -> {args.out}"
    t0 = time.perf_counter()
    add = args.total_timesteps if args.resume is not None else None
    out = train(
        cfg,
        args.out,
        resume=args.resume,
        progress=not args.no_progress,
        add_timesteps=add,
        announce=lambda: print(start, flush=True),  # only once the run is accepted
    )
    total = json.loads((out / "config.json").read_text())["total_timesteps"]
    print(
        f"trained {cfg.algo} ({cfg.control}, {cfg.task}), configured for {total:,} steps in all "
        f"(SB3 rounds up to whole rollouts), in {time.perf_counter() - t0:.0f} s -> {out}"
    )
    return 0


def _report(args: argparse.Namespace) -> int:
    _need_training_extra("report")
    from baselines.report import ReportConfig, write_report

    cfg = ReportConfig(
        held_out_draws=args.draws,
        grid_points=args.grid,
        mission_draws=args.mission_draws,
        quick=args.quick,
    )
    t0 = time.perf_counter()
    paths = write_report(args.policy, args.out, cfg, direct_policy=args.direct_policy)
    print(f"report written in {time.perf_counter() - t0:.0f} s:")
    for p in paths:
        print(f"  {p}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from flapmav_env.bench import main as bench_main

    return bench_main(quick=args.quick)


def _add_flight_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fidelity", choices=["blade_element", "averaged"], default="blade_element")
    p.add_argument("--eps", type=float, default=0.1, help="plant patch width (rad), default 0.1")
    p.add_argument("--prefilter", choices=["gentle", "thesis"], default="gentle")
    p.add_argument(
        "--measurement", choices=["lag_compensated", "beat_mean", "instantaneous"], default="lag_compensated"
    )
    p.add_argument("--timing", choices=["per_wing", "right_wing"], default="per_wing")
    p.add_argument("--y-law", dest="y_law", choices=["printed", "lqr"], default="printed")
    p.add_argument("--integrator", choices=["impulse_rk4", "rk4", "frame_split"], default="impulse_rk4")
    p.add_argument(
        "--steps", type=int, default=None, help="steps per wingbeat (default: the integrator's, 20 / 80 / 6)"
    )
    p.add_argument("--duration", type=float, default=120.0, help="flight time (s)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flapmav", description=__doc__.splitlines()[0])
    from flapmav_env import __version__

    parser.add_argument("--version", action="version", version=f"flapmav {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="print the hover trim and an open-loop flight summary")
    demo.add_argument("--eps", type=float, default=0.1, help="continuity-patch width (rad), default 0.1")
    demo.add_argument("--seconds", type=float, default=1.0, help="open-loop flight time (s), default 1")
    demo.add_argument("--integrator", choices=["impulse_rk4", "rk4", "frame_split"], default="impulse_rk4")
    demo.add_argument(
        "--steps", type=int, default=None, help="steps per wingbeat (default: the integrator's, 20 / 80 / 6)"
    )
    demo.set_defaults(func=_demo)
    mission = sub.add_parser("mission", help="fly the chapter-7 mission with the thesis LQI controller")
    mission.add_argument("--case", choices=["nominal", "perturbed", "both"], default="both")
    mission.add_argument("--schedule", metavar="FILE", help=SCHEDULE_HELP)
    _add_flight_options(mission)
    mission.add_argument("--json", action="store_true", help="machine-readable output")
    mission.set_defaults(func=_mission)
    figures = sub.add_parser("figures", help="reproduce Figs. 7.1-7.13 as PNG")
    figures.add_argument("--out", default="figures", help="output directory (default ./figures)")
    _add_flight_options(figures)
    figures.set_defaults(func=_figures)
    tr = sub.add_parser(
        "train",
        help="train a residual (or direct) policy with stable-baselines3",
        description="Train a policy with stable-baselines3. Options left out come from --config, "
        "else (with --resume) from the run's own config.json, else from TrainConfig's defaults "
        "(residual PPO on the track task, default randomisation, 64 envs, 2,000,000 steps; "
        "docs/envs.md, 'Training').",
    )
    tr.add_argument("--out", required=True, help="run directory")
    tr.add_argument(
        "--config", help="JSON file of TrainConfig fields, or a shipped config's name (configs_*.json)"
    )
    tr.add_argument("--algo", choices=["ppo", "sac"])
    tr.add_argument("--task", choices=["hover", "track", "mission"])
    tr.add_argument("--control", choices=["residual", "direct"])
    tr.add_argument("--randomize", choices=["none", "default", "thesis_perturbed"])
    tr.add_argument("--num-envs", dest="num_envs", type=int)
    tr.add_argument("--n-steps", dest="n_steps", type=int, help="steps per env in each PPO rollout")
    tr.add_argument(
        "--batch-size",
        dest="batch_size",
        type=int,
        help="mini-batch size (PPO: at most n_steps x num_envs; SAC uses at most 1024)",
    )
    tr.add_argument(
        "--total-timesteps",
        dest="total_timesteps",
        type=int,
        help="the run's total steps; with --resume, the steps to add (default: on to the run's total)",
    )
    tr.add_argument(
        "--ensemble-steps",
        dest="ensemble_steps",
        type=_ensemble_steps,
        help="checkpoint steps to average into ensemble/, comma-separated, or 'none'",
    )
    tr.add_argument("--seed", type=int)
    tr.add_argument("--resume", help="checkpoint .zip to continue from")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.set_defaults(func=_train)
    rep = sub.add_parser("report", help="LQI-vs-learned benchmark report (Markdown + HTML + PNG)")
    rep.add_argument(
        "--policy",
        default="models/residual_ppo_hover",
        help="policy dir of the residual policy (a run's best/ or ensemble/, or models/...)",
    )
    rep.add_argument("--direct-policy", default=None, help="run dir of a direct policy (optional)")
    rep.add_argument("--out", default="report", help="output directory")
    rep.add_argument("--draws", type=int, default=200, help="held-out uncertainty draws")
    rep.add_argument("--grid", type=int, default=7, help="robustness grid points per axis")
    rep.add_argument(
        "--mission-draws",
        dest="mission_draws",
        type=int,
        default=16,
        help="draws per ε value of the patch-width sweep, section (e) (flown on the policy's training task)",
    )
    rep.add_argument("--quick", action="store_true", help="short episodes (for smoke tests)")
    rep.set_defaults(func=_report)
    bench = sub.add_parser("bench", help="throughput benchmarks (simulator, envs, mission)")
    bench.add_argument("--quick", action="store_true", help="smaller sizes, shorter timings")
    bench.set_defaults(func=_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (InvalidConfigError, InvalidParameterError, InvalidInputError) as e:
        # A bad option value is a usage error (exit 2 with the message), not a crash;
        # other errors (shapes, internal failures) keep their traceback.
        parser.exit(2, f"flapmav: error: {e}\n")
    except BrokenPipeError:
        # `flapmav demo | head`: the reader left; silence the flush at exit as well.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
