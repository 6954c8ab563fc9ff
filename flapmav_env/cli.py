"""The ``flapmav`` command line: one entry point, one subcommand per job.

``flapmav demo`` prints the nominal vehicle's hover trim and a short open-loop
flight summary. Later subcommands (mission, figures, train, report, bench)
are added here as they land.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import numpy as np

from flapmav_env import TRIM_INPUTS, Batch, VehicleParams, cycle_average, hover_limit_cycle


def _demo(args: argparse.Namespace) -> int:
    p = VehicleParams(patch_width_rad=args.eps)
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
    print(f"\nOpen-loop flight at trim for {args.seconds:g} s (truth model, {args.steps} RK4 steps/beat):")
    batch = Batch(p, num_vehicles=2, steps_per_beat=args.steps)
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
    print("\nStarted on the limit cycle the vehicle stays near hover; from rest it tumbles.")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flapmav", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="print the hover trim and an open-loop flight summary")
    demo.add_argument("--eps", type=float, default=0.1, help="continuity-patch width (rad), default 0.1")
    demo.add_argument("--seconds", type=float, default=1.0, help="open-loop flight time (s), default 1")
    demo.add_argument("--steps", type=int, default=80, help="RK4 steps per wingbeat, default 80")
    demo.set_defaults(func=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
