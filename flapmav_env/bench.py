"""``flapmav bench``: throughput of the simulator, the envs and the mission, with
thread scaling and the ratio against a plain NumPy step (``benchmarks/numpy_step.py``
of the source tree). Prints a table; speed belongs here, not in timed tests."""

from __future__ import annotations

import importlib.util
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flapmav_env import Batch, VehicleParams, hover_limit_cycle, vehicle_size_bytes
from flapmav_env._core import lane_code

if TYPE_CHECKING:
    from flapmav_env.envs import Integrator


def cpu_name() -> str:
    """The CPU's model name (Linux `/proc/cpuinfo`), else what `platform` knows."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _window(fn: Any, work: float, min_time_s: float) -> float:
    """Rate of `fn` (doing `work` units per call) over one window of >= `min_time_s`."""
    reps, t0 = 0, time.perf_counter()
    while True:
        fn()
        reps += 1
        dt = time.perf_counter() - t0
        if dt >= min_time_s:
            return work * reps / dt


def _rate(fn: Any, work: float, min_time_s: float = 0.5, rounds: int = 3) -> float:
    """Best rate over `rounds` windows of at least `min_time_s` each: the machine's
    other load only ever slows a window down, so the fastest is the least disturbed."""
    fn()  # warm-up
    return max(_window(fn, work, min_time_s) for _ in range(rounds))


def _batch_stepper(
    n: int, threads: int, integrator: Integrator, unequal_rates: bool = False
) -> tuple[Callable[[], None], int]:
    """A function that flies a batch of `n` vehicles ~2048 wingbeats in all, with
    inputs changing every wingbeat, and that wingbeat count. The amplitudes vary
    (0.5 ± 0.01, each wing its own); with `unequal_rates` the phase rates too
    (uRW = −uLW ~ 0.01 N(0, 1), as a yaw command gives), so the wings' cycles drift
    apart and their segment boundaries interleave more."""
    p = VehicleParams()
    b = Batch(
        p, num_vehicles=n, initial_state=hover_limit_cycle(p), num_threads=threads, integrator=integrator
    )
    rng = np.random.default_rng(0)
    us = [np.column_stack([np.zeros((n, 2)), 0.5 + 0.01 * rng.standard_normal((n, 4))]) for _ in range(4)]
    if unequal_rates:
        for u in us:
            u[:, 0] = 0.01 * rng.standard_normal(n)
            u[:, 1] = -u[:, 0]
    k = [0]
    beats = max(1, 2048 // n)
    x0 = np.tile(hover_limit_cycle(p), (n, 1))

    def step() -> None:
        for _ in range(beats):
            b.set_inputs(us[k[0] % 4])
            b.step(1)
            k[0] += 1
            # Open-loop flight drifts off hover: restart on the orbit long before any
            # vehicle can diverge (a diverged vehicle is no longer stepped).
            if k[0] % 120 == 0:
                b.reset(x0)

    return step, n * beats


def batch_rate(
    n: int,
    threads: int,
    min_time_s: float = 0.5,
    integrator: Integrator = "impulse_rk4",
    unequal_rates: bool = False,
) -> float:
    return _rate(*_batch_stepper(n, threads, integrator, unequal_rates), min_time_s)


def batch_scaling(n: int, min_time_s: float = 0.5, rounds: int = 4) -> tuple[float, float]:
    """Best 1-thread and 2-thread rates (default integrator) over interleaved windows:
    alternating the two puts them in the same stretches of this shared VM's load, so
    their ratio compares the thread counts rather than two different moments."""
    (one, work), (two, _) = _batch_stepper(n, 1, "impulse_rk4"), _batch_stepper(n, 2, "impulse_rk4")
    one(), two()  # warm-up
    r1 = r2 = 0.0
    for _ in range(rounds):
        r1 = max(r1, _window(one, work, min_time_s))
        r2 = max(r2, _window(two, work, min_time_s))
    return r1, r2


def numpy_rate(n: int) -> float | None:
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "numpy_step.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location("numpy_step", path)
    if spec is None or spec.loader is None:
        return None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    p = VehicleParams()
    nb = mod.NumpyBatch(n, p, hover_limit_cycle(p))
    a = 0.5 + 0.01 * np.random.default_rng(0).standard_normal(n)
    return _rate(lambda: nb.step(a, a), n, 1.0)


def env_rates(num_envs: int) -> tuple[float, float]:
    import gymnasium as gym

    from flapmav_env.envs import FlapMAVVectorEnv

    venv = FlapMAVVectorEnv(num_envs, task="mission", control="residual")
    venv.reset(seed=0)
    a = np.zeros((num_envs, 6), np.float32)
    vec = _rate(lambda: venv.step(a), num_envs, 1.0)
    env = gym.make("FlapMAV-Mission-v0").unwrapped
    env.reset(seed=0)
    z = np.zeros(6, np.float32)

    def single() -> None:
        for _ in range(200):
            _, _, terminated, truncated, _ = env.step(z)
            if terminated or truncated:  # (once per 28 920 steps of the mission)
                env.reset()

    return vec, _rate(single, 200, 1.0)


def mission_time(rounds: int = 3, integrator: Integrator = "impulse_rk4") -> float:
    """Best of `rounds` wall times of the 120-s nominal mission on one thread."""
    from flapmav_env.mission import fly_missions

    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        fly_missions([{"record": False, "integrator": integrator}], num_threads=1)
        best = min(best, time.perf_counter() - t0)
    return best


def main(quick: bool = False) -> int:
    t = 0.2 if quick else 0.6
    sizes = [1, 64, 1024] if quick else [1, 64, 1024, 16384]
    print(
        f"flapmav bench on {cpu_name()} ({platform.machine()}, {os.cpu_count()} cores, "
        f"lane code {lane_code()}), "
        "default accuracy (impulse_rk4, 20 steps/beat: <= 1e-6 relative position error after 0.25 s)"
    )
    print(
        f"memory: {vehicle_size_bytes()} bytes per vehicle "
        f"({vehicle_size_bytes() * 16384 / 2**20:.1f} MiB for 16384 vehicles)"
    )
    print(f"{'batch size':>10s} {'1 thread (beats/s)':>20s} {'2 threads (beats/s)':>20s} {'scaling':>8s}")
    rates = {}
    for n in sizes:
        r1, r2 = batch_scaling(n, t)
        rates[n] = r2
        print(f"{n:10d} {r1:20,.0f} {r2:20,.0f} {r2 / r1:8.2f}")
    hard = {n: batch_rate(n, 2, t, unequal_rates=True) for n in sizes if n >= 64}
    print(
        "the same, 2 threads, unequal wing phase rates (uRW = -uLW ~ 0.01 N(0,1)): "
        + ", ".join(f"N={n}: {r:,.0f}" for n, r in hard.items())
        + " beats/s"
    )
    n_ref = 1024 if not quick else 64
    rk4 = batch_rate(n_ref, 2, t, integrator="rk4")
    print(
        f"classic RK4 (80 steps/beat, same accuracy), N={n_ref}, 2 threads: {rk4:,.0f} beats/s "
        f"(impulse split is {rates[n_ref] / rk4:.1f}x faster)"
    )
    frame = batch_rate(n_ref, 2, t, integrator="frame_split")
    print(
        f"frame split (6 steps/beat, <= 1e-6 off the symmetry plane too), N={n_ref}, 2 threads: "
        f"{frame:,.0f} beats/s ({frame / rates[n_ref]:.2f}x the default)"
    )
    npr = numpy_rate(n_ref)
    if npr is not None:
        print(
            f"numpy reference (N={n_ref}, classic RK4 at 80 steps/beat): {npr:,.0f} beats/s -> Rust is "
            f"{rk4 / npr:.0f}x faster with the same scheme, {rates[n_ref] / npr:.0f}x at the default"
        )
    else:
        print("numpy reference: skipped (benchmarks/numpy_step.py is in the repository, not the package)")
    vec, single = env_rates(1024 if not quick else 64)
    print(
        f"vector env (residual, LQI base in Rust, {1024 if not quick else 64} envs): {vec:,.0f} env-steps/s"
    )
    print(f"single env step(): {single:,.0f} steps/s")
    print(f"120-s thesis mission, LQI, 1 thread: {mission_time():.2f} s")
    print(f"  the same with the frame split: {mission_time(integrator='frame_split'):.2f} s")
    return 0
