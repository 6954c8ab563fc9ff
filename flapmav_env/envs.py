"""Gymnasium environments of the flapping-wing MAV.

One implementation of the task (:class:`flapmav_env._core.EnvCore`, in Rust:
action mapping, the thesis LQI controller as residual base, observation, reward,
termination) serves the single env :class:`FlapMAVEnv`, the native vector env
:class:`FlapMAVVectorEnv` and the SB3 adapter (:mod:`flapmav_env.sb3`), all
through :class:`Driver`, which owns the per-env random streams, the randomised
vehicles and the task schedules.
"""

from __future__ import annotations

import functools
import numbers
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from flapmav_env._core import EnvCore, VehicleParams, hover_limit_cycle, thesis_mission_schedule
from flapmav_env.errors import DTypeError, InvalidConfigError
from flapmav_env.randomization import Randomization, resolve

# The native core's option values (validated there; a bad one raises InvalidConfigError).
Control = Literal["direct", "residual"]
Fidelity = Literal["blade_element", "averaged"]
Prefilter = Literal["gentle", "thesis"]
Measurement = Literal["lag_compensated", "beat_mean", "instantaneous"]
Timing = Literal["right_wing", "per_wing"]
Integrator = Literal["impulse_rk4", "rk4", "frame_split"]

__all__ = ["OBS_NAMES", "TASKS", "Driver", "FlapMAVEnv", "FlapMAVVectorEnv", "Task"]

OBS_NAMES: tuple[str, ...] = (
    "e1 x error (m)",
    "e2 u - xdot_ref (m/s)",
    "e3 int e1 (m s)",
    "e4 y error (m)",
    "e5 v - ydot_ref (m/s)",
    "e6 g psi - yddot_ref (m/s^2)",
    "e7 g r - y3_ref (m/s^3)",
    "e8 int e4 (m s)",
    "e9 z error (m)",
    "e10 w - zdot_ref (m/s)",
    "e11 int e9 (m s)",
    "theta (rad)",
    "eta = q - b5 w (rad/s)",
    "e12 phi error (rad)",
    "e13 p - phidot_ref (rad/s)",
    "e14 int e12 (rad s)",
    "xddot_ref (m/s^2)",
    "y4_ref (m/s^4)",
    "zddot_ref (m/s^2)",
    "phiddot_ref (rad/s^2)",
    "phi (rad)",
    "theta (rad)",
    "psi (rad)",
    "u (m/s)",
    "v (m/s)",
    "w (m/s)",
    "p (rad/s)",
    "q (rad/s)",
    "r (rad/s)",
    "uRW applied",
    "uLW applied",
    "aRW1 - 0.5 (rad)",
    "aLW1 - 0.5 (rad)",
    "aRW2 - 0.5 (rad)",
    "aLW2 - 0.5 (rad)",
)

_OBS_BOUND = np.concatenate(
    [
        [
            2,
            20,
            1e3,
            2,
            20,
            200,
            2e3,
            1e3,
            2,
            20,
            1e3,
            1.2,
            2e3,
            3.2,
            200,
            1e3,
            50,
            50,
            50,
            50,
        ],  # errors, refs
        [3.2, 1.2, 1.2, 20, 20, 20, 100, 100, 100],  # attitude, velocity, rates
        [1, 1, 1, 1, 1, 1],  # last inputs
    ]
).astype(np.float32)
REWARD_TERMS = ("tracking", "heading", "attitude", "effort", "smoothness", "crash")

INFO_KEYS = (
    *(f"reward_{n}" for n in REWARD_TERMS),
    "state",
    "measured_state",
    "reference",
    "command",
    "first_command",
    "inputs",
    "lqi_inputs",
    "saturated",
    "time_s",
    "crashed",
    "diverged",
    "termination_reason",
    "episode_start",
    "draw",
)
"""The keys of an env's step and reset info (``Driver.info``)."""


@dataclass(frozen=True)
class Task:
    """A tracking task: episode length and how each episode's commands are drawn."""

    name: str
    duration_s: float
    start_offsets: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """Task's own initial offsets (position m, attitude rad, velocity m/s, rate rad/s)."""

    def schedule(self, rng: np.random.Generator, start: np.ndarray) -> list[tuple[float, list[float]]]:
        """Commands of one episode; `start` is the initial state's offset from the orbit.

        Every task's reference starts at rest at the start position and heading, and
        the prefilters steer it to the task's commands: a step error of a centimetre
        straight into the thesis gains saturates the z-θ loop within a few wingbeats
        (the LQI then loses most randomised episodes at once). With no initial offset
        (e.g. the thesis cases) the schedule is exactly the task's own."""
        first = [float(start[0]), float(start[1]), float(start[2]), float(start[3])]
        if self.name == "mission":
            points = [(t, list(c)) for t, c in thesis_mission_schedule()]
        elif self.name == "hover":
            points = [(0.0, [0.0, 0.0, 0.0, 0.0])]
        else:
            # track: a new random waypoint every 8 s after a 1 s hover.
            points = [(0.0, [0.0, 0.0, 0.0, 0.0])]
            t = 1.0
            while t < self.duration_s:
                wp = rng.uniform([-0.15, -0.2, -0.2, -0.1], [0.15, 0.2, 0.2, 0.1])
                points.append((t, [float(v) for v in wp]))
                t += 8.0
        if any(first):
            points[0] = (0.01, points[0][1])
            points.insert(0, (0.0, first))
        return points


TASKS: dict[str, Task] = {
    "hover": Task("hover", 3.0, start_offsets=(0.05, 0.002, 0.001, 0.01)),
    "track": Task("track", 20.0),
    "mission": Task("mission", 120.0),
}

_ENV_KWARGS = (
    "task",
    "control",
    "fidelity",
    "randomize",
    "wingbeats_per_step",
    "render_mode",
    "prefilter",
    "measurement",
    "timing",
    "residual_scale",
    "steps_per_beat",
    "integrator",
    "reward",
    "duration_s",
    "num_threads",
)


class Driver:
    """N episodes of a task over one :class:`EnvCore`: seeding, draws, reset, step."""

    def __init__(
        self,
        num_envs: int,
        task: str = "hover",
        control: Control = "residual",
        fidelity: Fidelity = "blade_element",
        randomize: Randomization | str | None = None,
        wingbeats_per_step: int = 1,
        prefilter: Prefilter = "gentle",
        measurement: Measurement = "lag_compensated",
        timing: Timing = "right_wing",
        residual_scale: float | tuple[float, ...] = (0.5, 2.0, 0.5, 2.0, 0.005, 0.005),
        steps_per_beat: int | None = None,
        integrator: Integrator = "impulse_rk4",
        reward: dict[str, float] | None = None,
        duration_s: float | None = None,
        num_threads: int | None = None,
    ) -> None:
        if task not in TASKS:
            raise InvalidConfigError(f"`task` must be one of {sorted(TASKS)}, got {task!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise InvalidConfigError(f"`num_envs` must be a positive integer, got {num_envs!r}")
        self.task = TASKS[task]
        if reward is not None and not isinstance(reward, dict):
            raise InvalidConfigError(
                f"`reward` must be a dict of weight overrides, e.g. {{'effort_weight': 0.2}}; got {reward!r}"
            )
        # Types first, so that a wrong one is named here rather than by the binding.
        for name, v in (
            ("control", control),
            ("fidelity", fidelity),
            ("prefilter", prefilter),
            ("measurement", measurement),
            ("timing", timing),
            ("integrator", integrator),
        ):
            if not isinstance(v, str):
                raise DTypeError(f"`{name}` must be a string, got {type(v).__name__} {v!r}")
        for key, w in (reward or {}).items():
            if not isinstance(key, str):
                raise DTypeError(
                    f"`reward` keys must be weight names (str), got {type(key).__name__} {key!r}"
                )
            if not isinstance(w, numbers.Real) or isinstance(w, bool):
                raise DTypeError(f"`reward[{key!r}]` must be a real number, got {type(w).__name__} {w!r}")
        scale = _residual_scale(residual_scale)
        if duration_s is not None:
            if not isinstance(duration_s, numbers.Real) or isinstance(duration_s, bool):
                raise DTypeError(
                    f"`duration_s` must be a real number of seconds, got {type(duration_s).__name__} {duration_s!r}"
                )
            try:
                seconds = float(duration_s)
            except OverflowError:  # an int beyond the float range
                seconds = float("inf")
            self.task = Task(self.task.name, seconds, self.task.start_offsets)
        self.randomization = resolve(randomize)
        self.control = control
        self.prefilter = prefilter
        self.measurement = measurement
        self.timing = timing
        self.wingbeats_per_step = wingbeats_per_step
        self.num_envs = int(num_envs)
        if self.randomization.design == "true" and self.num_envs > 1:
            raise InvalidConfigError("randomization `design='true'` needs one env per design (num_envs=1)")
        # With design "true" the controller is designed anew on each episode's drawn
        # vehicle (at reset); until then on the nominal one.
        self.design = self.randomization.design_params() if self.randomization.design != "true" else None
        self._core_options: dict[str, Any] = dict(
            control=control,
            duration_s=self.task.duration_s,
            wingbeats_per_step=wingbeats_per_step,
            residual_scale=scale,
            prefilter=prefilter,
            measurement=measurement,
            timing=timing,
            fidelity=fidelity,
            steps_per_beat=steps_per_beat,
            integrator=integrator,
            max_position_error_m=0.5 if task == "hover" else 1.0,
            reward=reward,
            num_threads=num_threads,
        )
        self.core = EnvCore(self.num_envs, design=self.design, **self._core_options)
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        # Each stream's seed (Gymnasium's `np_random_seed`): -1 until seeded.
        self.seeds: list[int] = [-1] * self.num_envs
        self.draws: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        self.first_commands = np.zeros((self.num_envs, 4))
        self.last_report: dict[str, Any] = {}
        self.render_mode = None

    def seed(self, index: int, seed: int | None) -> None:
        """Start env `index`'s stream from `seed` (None: fresh entropy)."""
        self.rngs[index], self.seeds[index] = seeding.np_random(seed)

    def reset(self, indices: list[int]) -> dict[str, Any]:
        """Draw and start new episodes in `indices`; returns their reports."""
        params, x0s, schedules = [], [], []
        for i in indices:
            rng = self.rngs[i]
            p, offset = self.randomization.sample(rng, VehicleParams.nominal())
            h = self.task.start_offsets
            offset = offset + rng.uniform(-1.0, 1.0, 12) * np.repeat(h, 3)
            x0 = hover_limit_cycle(p) + offset
            sched = self.task.schedule(rng, offset)
            params.append(p)
            x0s.append(x0)
            schedules.append(sched)
            self.draws[i] = {"params": p.to_dict(), "initial_offset": offset.copy()}
            self.first_commands[i] = sched[0][1]
        if self.randomization.design == "true" and indices:
            # One env (checked at construction): its controller is designed on this draw.
            self.core = EnvCore(self.num_envs, design=params[0], **self._core_options)
        rep = self.core.reset(list(indices), params, np.asarray(x0s, dtype=np.float64), schedules)
        return rep

    def step(self, actions: np.ndarray) -> dict[str, Any]:
        rep = self.core.step(actions)
        self.last_report = rep
        return rep

    def info(
        self,
        rep: dict[str, Any],
        k: int,
        index: int,
        episode_start: bool,
        keys: frozenset[str] | None = None,
    ) -> dict[str, Any]:
        """The info dict of row `k` of a report (env `index`): every key of
        :data:`INFO_KEYS`, or only `keys` (only those built; none for an empty set)."""
        if keys is not None:
            # (Key by key costs ~10 % more than the whole dict below, built at once.)
            return (
                {n: _INFO_VALUES[n](self, rep, k, index, episode_start) for n in _ordered(keys)}
                if keys
                else {}
            )
        info: dict[str, Any] = {
            f"reward_{n}": float(rep["reward_terms"][k, j]) for j, n in enumerate(REWARD_TERMS)
        }
        reason = rep["termination_reason"][k]
        info.update(
            state=rep["state"][k].copy(),
            measured_state=rep["measured_state"][k].copy(),
            reference=rep["reference"][k].copy(),
            command=rep["command"][k].copy(),
            first_command=self.first_commands[index].copy(),
            inputs=rep["inputs"][k].copy(),
            lqi_inputs=rep["lqi_inputs"][k].copy(),
            saturated=bool(rep["saturated"][k]),
            time_s=float(rep["time_s"][k]),
            crashed=_crashed(reason),
            diverged=reason == "diverged",
            termination_reason=reason,
            episode_start=episode_start,
            draw=_copy_draw(self.draws[index]),
        )
        return info

    def vector_info(self, rep: dict[str, Any], episode_start: np.ndarray) -> dict[str, Any]:
        """Gymnasium vector-env info: arrays with one row per env."""
        info: dict[str, Any] = {
            f"reward_{n}": rep["reward_terms"][:, j].copy() for j, n in enumerate(REWARD_TERMS)
        }
        reasons = rep["termination_reason"]
        info.update(
            state=rep["state"],
            measured_state=rep["measured_state"],
            reference=rep["reference"],
            command=rep["command"],
            first_command=self.first_commands.copy(),
            inputs=rep["inputs"],
            lqi_inputs=rep["lqi_inputs"],
            saturated=rep["saturated"],
            time_s=rep["time_s"],
            crashed=np.array([_crashed(r) for r in reasons]),
            diverged=np.array([r == "diverged" for r in reasons]),
            # (None where no episode ended, as the single env and SyncVectorEnv report it.)
            termination_reason=np.array(list(reasons), dtype=object),
            episode_start=episode_start.copy(),
        )
        for key in list(info):
            info["_" + key] = np.ones(self.num_envs, dtype=bool)
        # A draw changes only when an episode starts: reported in those rows
        # (masked by ``_draw``, Gymnasium's convention), not copied every step.
        draw = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(episode_start):
            draw[i] = _copy_draw(self.draws[int(i)])
        info["draw"], info["_draw"] = draw, episode_start.copy()
        return info


def _reward_term(j: int) -> Callable[[Driver, dict[str, Any], int, int, bool], Any]:
    return lambda d, rep, k, i, start: float(rep["reward_terms"][k, j])


def _row(key: str) -> Callable[[Driver, dict[str, Any], int, int, bool], Any]:
    return lambda d, rep, k, i, start: rep[key][k].copy()


@functools.lru_cache(maxsize=64)
def _ordered(keys: frozenset[str]) -> tuple[str, ...]:
    """`keys` in the order of INFO_KEYS (once per set: an adapter asks every step)."""
    return tuple(n for n in INFO_KEYS if n in keys)


def _crashed(reason: str | None) -> bool:
    return reason is not None and reason != "diverged"


# How `Driver.info` builds each of INFO_KEYS alone from row k of a report (env i),
# as its whole dict does (tests/test_envs.py checks key by key): copies, so that a
# caller's change to an info never reaches the env.
_INFO_VALUES: dict[str, Callable[[Driver, dict[str, Any], int, int, bool], Any]] = {
    **{f"reward_{n}": _reward_term(j) for j, n in enumerate(REWARD_TERMS)},
    **{key: _row(key) for key in ("state", "measured_state", "reference", "command")},
    "first_command": lambda d, rep, k, i, start: d.first_commands[i].copy(),
    **{key: _row(key) for key in ("inputs", "lqi_inputs")},
    "saturated": lambda d, rep, k, i, start: bool(rep["saturated"][k]),
    "time_s": lambda d, rep, k, i, start: float(rep["time_s"][k]),
    "crashed": lambda d, rep, k, i, start: _crashed(rep["termination_reason"][k]),
    "diverged": lambda d, rep, k, i, start: rep["termination_reason"][k] == "diverged",
    "termination_reason": lambda d, rep, k, i, start: rep["termination_reason"][k],
    "episode_start": lambda d, rep, k, i, start: start,
    "draw": lambda d, rep, k, i, start: _copy_draw(d.draws[i]),
}


def _copy_draw(draw: dict[str, Any]) -> dict[str, Any]:
    """A copy of an episode's draw that the caller may change freely.

    The draw is a dict of floats (``params``) and one array (``initial_offset``),
    so two levels of copy are a deep copy; ``copy.deepcopy`` took half of a
    single env's ``step()``.
    """
    return {k: v.copy() for k, v in draw.items()}


def _spaces() -> tuple[spaces.Box, spaces.Box]:
    action = spaces.Box(-1.0, 1.0, (6,), np.float32)
    obs = spaces.Box(-_OBS_BOUND, _OBS_BOUND, dtype=np.float32)
    return action, obs


def _residual_scale(value: Any) -> list[float]:
    """`residual_scale` as 1 or 6 floats (ranges are checked by the core)."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return [float(value)]
    try:
        if isinstance(value, str):
            raise TypeError
        return [float(v) for v in value]
    except (TypeError, ValueError):
        raise InvalidConfigError(
            f"`residual_scale` must be a number or 6 numbers in [0, 100], got {value!r}"
        ) from None


def _check_options(options: dict[str, Any] | None) -> None:
    # Everything an episode draws comes from the seed and the env's arguments; an
    # option silently ignored (e.g. Gymnasium's ``reset_mask``) would mislead.
    if options:
        raise InvalidConfigError(
            f"reset `options` are not used by FlapMAV envs (got keys {sorted(options)}); "
            "pass task settings as env arguments"
        )


def _check_kwargs(kwargs: dict[str, Any], extra: tuple[str, ...] = ()) -> None:
    for k in kwargs:
        if k not in _ENV_KWARGS:
            allowed = ", ".join((*_ENV_KWARGS, *extra))
            raise InvalidConfigError(f"unknown env argument `{k}`; allowed: {allowed}")


class FlapMAVEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    An insect-scale flapping-wing micro air vehicle (90 mg, two independently driven
    triangular wings, ~241 Hz wingbeat; Vernekar 2012, Ohio State MS thesis) must
    track a reference. Each wing follows a split-cycle wingbeat (up-stroke amplitude
    a1, down-stroke amplitude a2, phase rate u per wing, held for one cycle); the
    truth model integrates instantaneous blade-element loads through 6-DOF
    rigid-body equations (body x up). The reference is the thesis prefilters'
    response to the task's commands. Tasks: ``hover`` (hold the origin from a
    randomised start on the hover limit cycle, 3 s), ``track`` (a random waypoint
    every 8 s after a 1-s hover, 20 s) and ``mission`` (the thesis's 5-waypoint mission, 120 s).

    ## Action Space

    ``Box(-1, 1, (6,), float32)`` over [uRW, uLW, aRW1, aLW1, aRW2, aLW2], held for
    ``wingbeats_per_step`` wingbeats (fewer in a step that ends the episode). ``control="direct"``: u = 0.9·a (phase rate,
    |u| < 1), amplitude = 0.5 + 0.5·a (rad, in [0, 1]). ``control="residual"``:
    inputs = thesis LQI inputs + G1⁺·(s_v ⊙ a[0:4]) + G2·(s_n ⊙ a[4:6]): the residual
    corrects the thesis's four virtual inputs (ΔΛ1 = ẍ, ΔΛ2 = ṙ, ΔΛ3 = ẇ, ΔΛ4 = ṗ
    corrections, ``residual_scale`` default 0.5 m/s², 2 rad/s², 0.5 m/s², 2 rad/s²) and
    adds the two null-space inputs (G2, default 0.005 each), all through the thesis
    allocation (Eq. 6.11); a raw per-input residual is badly conditioned on this
    vehicle (a 2e-4 rad left/right amplitude asymmetry turns the heading by 0.5 rad). Clipped to |u| ≤ 0.9, a ∈ [0, 1]; zero action is exactly the thesis controller.
    The LQI base is updated at every wingbeat, also inside a step of several
    wingbeats, while the residual is held; a ``control="direct"`` policy's inputs are
    held for the whole step. So :class:`~flapmav_env.policies.LQIPolicy` in a direct env
    flies the zero-residual trajectory only at ``wingbeats_per_step=1`` (the default);
    at 5 it holds the LQI's inputs for 5 beats and loses most hover episodes.
    Values outside [-1, 1] are clipped; NaN/inf raise ``InvalidInputError``.

    ## Observation Space

    ``Box(float32, (35,))``, built from the measured state (default: wingbeat mean
    with its half-beat lag compensated) and the thesis's error coordinates:

    | index | observation | unit | bound |
    |---|---|---|---|
    | 0–2 | e1 = x − x_ref, e2 = u − ẋ_ref, ∫e1 | m, m/s, m·s | 2, 20, 1e3 |
    | 3–7 | e4 = y − y_ref, e5 = v − ẏ_ref, e6 = gψ − ÿ_ref, e7 = g r − y⁽³⁾_ref, ∫e4 | m … m·s | 2, 20, 200, 2e3, 1e3 |
    | 8–12 | e9 = z − z_ref, e10 = w − ż_ref, ∫e9, θ, η = q − b5 w | m, m/s, m·s, rad, rad/s | 2, 20, 1e3, 1.2, 2e3 |
    | 13–15 | e12 = φ − φ_ref, e13 = p − φ̇_ref, ∫e12 | rad, rad/s, rad·s | 3.2, 200, 1e3 |
    | 16–19 | ẍ_ref, y⁽⁴⁾_ref, z̈_ref, φ̈_ref | m/s², m/s⁴, m/s², rad/s² | 50 |
    | 20–22 | φ, θ, ψ | rad | 3.2, 1.2, 1.2 |
    | 23–25 | u, v, w (body velocity) | m/s | 20 |
    | 26–28 | p, q, r (body rates) | rad/s | 100 |
    | 29–34 | last applied inputs minus trim [0, 0, 0.5, 0.5, 0.5, 0.5] | -, rad | 1 |

    Observations are clipped to these bounds.

    ## Rewards

    Per wingbeat on the true state, averaged over the step, plus per-step action terms
    (each term is in ``info["reward_<name>"]``):

    - ``tracking`` = exp(−(|p − p_ref| / 0.01 m)²) ∈ (0, 1]
    - ``heading`` = 0.2·exp(−((φ − φ_ref) / 0.05 rad)²)
    - ``attitude`` = −0.1·(θ² + ψ²) / (0.1 rad)², each angle counted up to the tilt
      limit (1 rad), which only a terminating beat exceeds; so a step's reward is at
      least −30.1 with the default weights
    - ``effort`` = −0.02·mean(a²), ``smoothness`` = −0.02·mean((a − a_prev)²)
    - ``crash`` = −10 on termination

    ## Info

    Every step's ``info`` (arrays with one row per env in the vector env):

    - ``state``: the true state [x y z φ θ ψ u v w p q r] at the step end (m, rad, m/s, rad/s);
      ``measured_state``: what the controller measured (``measurement``);
    - ``reference``: the prefilters' [x, y, z, φ] reference; ``command``: the task's
      current step command (the prefilters' input); ``first_command``: the episode's first;
    - ``inputs``: the six inputs applied in the step's last wingbeat (after clipping; each
      wing's as it took them at its last cycle start, so with ``timing="per_wing"`` the
      left wing's are those of the update inside the beat);
      ``lqi_inputs``: the LQI base computed at the step end from ``measured_state``,
      i.e. the base of the *next* step's first wingbeat (so with a zero residual
      ``inputs`` equals the previous step's ``lqi_inputs``); ``saturated``: whether
      clipping changed an input in the step;
    - ``time_s``: the simulated time (s); ``episode_start``: True in a reset's info;
    - ``reward_<name>``: the reward terms above; ``crashed``, ``diverged`` and
      ``termination_reason`` (None, ``"position_error"``, ``"tilt"``, ``"rate"`` or
      ``"diverged"``): see Episode End; ``draw``: the episode's randomised parameters
      and start offset.

    ## Starting State

    On the vehicle's hover limit cycle (the periodic orbit at trim) plus offsets: the
    task's own (hover: ±5 cm, ±0.002 rad, ±0.001 m/s, ±0.01 rad/s, uniform; the hover
    reference starts at the start position and heading and is steered to the origin
    by the prefilters) and those of ``randomize``. One trim wingbeat is flown during
    reset so that the wingbeat-mean measurement exists.

    ## Episode End

    Terminated when |p − p_ref| > 1 m (0.5 m for hover), |θ| or |ψ| > 1 rad, a body
    rate > 100 rad/s, or the simulation diverges (non-finite state or Euler
    singularity; ``info["diverged"]``); ``info["crashed"]`` and
    ``info["termination_reason"]`` say which (a vehicle lost in the reset's warm-up
    beat, which only extreme parameters give, terminates at the first step). Truncated at the task's duration
    by the env itself when its simulated time reaches the task duration (``hover`` 3 s,
    ``track`` 20 s, ``mission`` 120 s, or ``duration_s``); a step of several wingbeats
    stops at the wingbeat that reaches it, and ``step()`` after it raises
    ``ResetNeeded``. The ids register no step
    limit: the number of steps in that time depends on the drawn vehicle's wingbeat
    rate and on ``wingbeats_per_step``, so a step count fixed at registration would cut
    some episodes short (``gymnasium.make(..., max_episode_steps=n)`` still adds one;
    its truncation is Gymnasium's ``TimeLimit``, after which stepping on is the
    caller's choice, as for any Gymnasium env).

    ## Arguments

    ``gymnasium.make("FlapMAV-Hover-v0", control="residual", fidelity="blade_element",
    randomize=None, wingbeats_per_step=1, render_mode=None, prefilter="gentle",
    measurement="lag_compensated", timing="right_wing",
    residual_scale=(0.5, 2.0, 0.5, 2.0, 0.005, 0.005), steps_per_beat=None,
    integrator="impulse_rk4", reward=None, duration_s=None, num_threads=None)``

    - ``control``: ``"residual"`` (default) or ``"direct"``.
    - ``fidelity``: ``"blade_element"`` (truth model, default) or ``"averaged"``.
    - ``randomize``: ``None``, ``"default"``, ``"thesis_perturbed"`` or a
      :class:`~flapmav_env.randomization.Randomization`; the draw is in ``info["draw"]``
      (native vector env: an object array of dicts in the rows where an episode starts,
      masked by ``info["_draw"]``; Gymnasium's ``sync``/``async`` vector envs instead merge
      the single envs' dicts into a nested dict of arrays, ``info["draw"]["params"][...]``).
    - ``prefilter``: ``"gentle"`` (default) or ``"thesis"`` (Table 6.1).
    - ``measurement``: ``"lag_compensated"`` (default), ``"beat_mean"``, ``"instantaneous"``.
    - ``timing``: when the thesis controller (the residual base, and the observation's
      error coordinates) updates: ``"right_wing"`` (default: once per step's wingbeat, at
      the right wing's cycle start; the left wing takes the latest inputs at its own) or
      ``"per_wing"`` (also at the left wing's cycle start inside the beat, as
      ``flapmav mission``'s default does; the action is held). Per-wing holds the heading
      about 8× tighter on the mission (``docs/envs.md``); the shipped policies were
      trained with ``"right_wing"``.
    - ``integrator``: ``"impulse_rk4"`` (default: RK4 on the state minus the exactly
      integrated load impulse, 20 steps/beat), ``"rk4"`` (classic, 80 steps/beat) or
      ``"frame_split"`` (translation and angular momentum in the step-start body frame,
      6 steps/beat, ≤ 1e-6 off the symmetry plane too; one vehicle at a time);
      ``steps_per_beat`` overrides the step count (all meet ≤ 1e-6 relative
      position error after 0.25 s of hover at their defaults).
    - ``reward``: overrides of the reward weights, e.g. ``{"effort_weight": 0.2}``
      (names: ``position_scale_m``, ``heading_weight``, ``heading_scale_rad``,
      ``attitude_weight``, ``attitude_scale_rad``, ``effort_weight``,
      ``smoothness_weight``, ``crash_penalty``; see ``docs/envs.md``).
    - ``num_threads``: ``None`` (one thread per core, default), ``1`` (the calling thread)
      or 2–256 (the calling thread and n − 1 helper threads, which stay awake for 1 ms
      after each step for the next one). Results are bit-identical whatever the choice.
    - ``render_mode``: ``None`` or ``"rgb_array"`` (a 360 × 480 frame: the trajectory and
      the body axes). ``gymnasium.make(..., render_mode="human")`` is Gymnasium's own
      wrapper around ``"rgb_array"`` and needs ``pygame``.
    - ``duration_s``: the episode length (s), in (0, 1e4]; ``None`` keeps the task's.

    ## Version History

    - v0: initial release.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012

    def __init__(self, task: str = "hover", render_mode: str | None = None, **kwargs: Any) -> None:
        _check_kwargs({"task": task, "render_mode": render_mode, **kwargs})
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidConfigError(f"`render_mode` must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.driver = Driver(1, task=task, **kwargs)
        # One frame per step: real time is the nominal wingbeat rate over the
        # wingbeats per step (~241 Hz at one).
        beats = int(kwargs.get("wingbeats_per_step", 1))
        fps = max(1, round(VehicleParams.nominal().omega_star_hz() / beats))
        self.metadata = {**type(self).metadata, "render_fps": fps}
        self.action_space, self.observation_space = _spaces()
        self._bound = _OBS_BOUND
        # The last 600 positions (2.5 s), for render().
        self._trail: deque[np.ndarray] = deque(maxlen=600)
        self._info: dict[str, Any] = {}
        # Why step() must wait for reset(): None once reset.
        self._needs_reset: str | None = "call reset() before step()"
        self._closed = False

    def _obs(self, rep: dict[str, Any]) -> np.ndarray:
        return np.clip(rep["obs"][0], -self._bound, self._bound).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: draw the vehicle, start offset and (Track) commands from the
        env's generator (seeded by `seed`, a non-negative int; None continues the stream)
        and return ``(observation, info)``. `options` is refused (none are defined)."""
        if self._closed:
            raise gym.error.ClosedEnvironmentError("the env is closed; make a new one")
        _check_options(options)
        if seed is not None and not _is_seed(seed):
            raise InvalidConfigError(f"`seed` must be a non-negative integer or None, got {seed!r}")
        super().reset(seed=None if seed is None else int(seed))
        self._needs_reset = None
        # The env's own seeded generator drives every draw of the episode.
        self.driver.rngs[0] = self.np_random
        rep = self.driver.reset([0])
        self._trail.clear()
        self._trail.append(rep["state"][0, :3].copy())
        self._info = self.driver.info(rep, 0, 0, True)
        return self._obs(rep), self._info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Fly one step (``wingbeats_per_step`` wingbeats) with `action` (6,), float32 or
        float64, finite (clipped to [-1, 1]); returns ``(observation, reward, terminated,
        truncated, info)``. After an episode ends, `reset()` must come first."""
        if self._closed:
            raise gym.error.ClosedEnvironmentError("the env is closed; make a new one")
        if self._needs_reset is not None:
            raise gym.error.ResetNeeded(self._needs_reset)
        a = np.asarray(action)
        if a.shape != (6,):
            from flapmav_env.errors import ShapeError

            raise ShapeError(f"`action` must have shape (6,); got {a.shape}")
        if a.dtype not in (np.float32, np.float64):
            raise DTypeError(f"`action` must be float32 or float64; got dtype {a.dtype}")
        if not np.isfinite(a).all():
            # (Here rather than in the driver, whose message would index a batch row.)
            from flapmav_env.errors import InvalidInputError

            k = int(np.flatnonzero(~np.isfinite(a))[0])
            raise InvalidInputError(f"`action`[{k}] = {a[k]}: must be finite (in [-1, 1])")
        rep = self.driver.step(a.reshape(1, 6))
        terminated = bool(rep["terminated"][0])
        truncated = bool(rep["time_up"][0]) and not terminated
        if terminated or truncated:
            # Stepping on would fly a lost vehicle or run past the task's clock.
            self._needs_reset = (
                f"the episode has ended ({'terminated' if terminated else 'truncated'}); call reset()"
            )
        self._trail.append(rep["state"][0, :3].copy())
        self._info = self.driver.info(rep, 0, 0, False)
        return self._obs(rep), float(rep["reward"][0]), terminated, truncated, self._info

    def close(self) -> None:
        """Mark the env closed: later `reset()`/`step()` raise `ClosedEnvironmentError`."""
        self._closed = True
        super().close()

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: a (360, 480, 3) uint8 frame of the episode's
        track and attitude; otherwise None."""
        if self.render_mode != "rgb_array":
            return None
        from flapmav_env.render import render_frame

        return render_frame(np.asarray(self._trail), self._info)


def _is_seed(s: Any) -> bool:
    """A seed Gymnasium's `np_random` takes: a non-negative integer (not a bool)."""
    return isinstance(s, int | np.integer) and not isinstance(s, bool) and bool(s >= 0)


def _seed_list(seed: Any, num_envs: int) -> list[int | None]:
    """A per-env seed list: `num_envs` entries, each a non-negative integer or None."""
    try:
        entries = list(seed)
    except TypeError:
        raise InvalidConfigError(
            f"`seed` must be an integer, None, or a list of {num_envs} entries (integers or None); got {seed!r}"
        ) from None
    if len(entries) != num_envs:
        raise InvalidConfigError(f"`seed` list must have {num_envs} entries, got {len(entries)}")
    out: list[int | None] = []
    for i, s in enumerate(entries):
        if s is None:
            out.append(None)
        elif _is_seed(s):
            out.append(int(s))
        else:
            raise InvalidConfigError(f"`seed[{i}]` must be a non-negative integer or None, got {s!r}")
    return out


class FlapMAVVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """N episodes of a FlapMAV task stepped in one Rust call (no Python loop over envs).

    Autoreset mode NEXT_STEP (declared in ``metadata["autoreset_mode"]``): the step
    after an episode ends returns that env's reset observation with reward 0 and
    ``info["episode_start"]`` set. Env ``i`` of ``reset(seed=s)`` is seeded ``s + i``,
    so it equals a single env reset with seed ``s + i``, bit for bit.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        task: str = "hover",
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        disable_env_checker: bool | None = None,
        **kwargs: Any,
    ) -> None:
        # (`disable_env_checker`: accepted as `gymnasium.make_vec` passes it through in
        # every mode; no env checker wraps a vector env, so there is nothing to disable.)
        del disable_env_checker
        _check_kwargs({"task": task, **kwargs}, extra=("max_episode_steps", "disable_env_checker"))
        if max_episode_steps is not None and not (
            isinstance(max_episode_steps, int | np.integer)
            and not isinstance(max_episode_steps, bool)
            and max_episode_steps > 0
        ):
            raise InvalidConfigError(
                f"`max_episode_steps` must be a positive integer, got {max_episode_steps!r}"
            )
        self.max_episode_steps = max_episode_steps
        if render_mode is not None:
            raise InvalidConfigError(
                "the vector env does not render; use a single env with render_mode='rgb_array'"
            )
        self.driver = Driver(num_envs, task=task, **kwargs)
        self.num_envs = self.driver.num_envs
        self.single_action_space, self.single_observation_space = _spaces()
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(obs, -_OBS_BOUND, _OBS_BOUND).astype(np.float32)

    @property
    def np_random_seed(self) -> tuple[int, ...]:  # type: ignore[override]  # (as SyncVectorEnv)
        """The seed of each env's stream, as ``SyncVectorEnv`` reports it after a reset: env i of
        ``reset(seed=s)`` has s + i; a list seeds each env; a stream started from
        fresh entropy reports that entropy's seed."""
        return tuple(self.driver.seeds)

    @property  # type: ignore[misc]  # (read-only, as SyncVectorEnv's)
    def np_random(self) -> tuple[np.random.Generator, ...]:  # type: ignore[override]
        """Each env's generator, the one that draws its episodes (as ``SyncVectorEnv``
        returns its envs'; read-only here too: seed through ``reset(seed=...)``)."""
        return tuple(self.driver.rngs)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every env's episode; returns ``(observations (N, 35), info of arrays)``.
        `seed`: an int s seeds env i with s + i (a single env's seed s + i flies the same
        episode), a list seeds each env (None keeps that env's stream), None continues
        every stream. `options` is refused (none are defined)."""
        if self.closed:
            raise gym.error.ClosedEnvironmentError("the vector env is closed; make a new one")
        _check_options(options)
        first = not hasattr(self, "_seeded")
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            if not _is_seed(seed):
                raise InvalidConfigError(
                    f"`seed` must be a non-negative integer, None, or a list of {self.num_envs} entries; "
                    f"got {seed!r}"
                )
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = _seed_list(seed, self.num_envs)
        for i, s in enumerate(seeds):
            # A None entry keeps env i's stream going, as a single env's reset() does
            # (only the first reset starts it from fresh entropy).
            if s is not None or first:
                self.driver.seed(i, s)
        self._seeded = True
        idx = list(range(self.num_envs))
        rep = self.driver.reset(idx)
        self._autoreset[:] = False
        self._steps[:] = 0
        return self._obs(rep["obs"]), self.driver.vector_info(rep, np.ones(self.num_envs, dtype=bool))

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env with `actions` (N, 6), float32 or float64; returns
        ``(observations, rewards, terminations, truncations, info)`` as arrays. Autoreset
        is NEXT_STEP: an env that ended resets at its next step, whose action it ignores."""
        if self.closed:
            raise gym.error.ClosedEnvironmentError("the vector env is closed; make a new one")
        if not hasattr(self, "_seeded"):
            raise gym.error.ResetNeeded("call reset() before step()")
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 6):
            from flapmav_env.errors import ShapeError

            raise ShapeError(f"`actions` must have shape ({self.num_envs}, 6); got {a.shape}")
        if a.dtype not in (np.float32, np.float64):
            raise DTypeError(f"`actions` must be float32 or float64; got dtype {a.dtype}")
        start = self._autoreset.copy()
        if start.any():
            # NEXT_STEP: these rows reset instead of acting, so their actions are
            # unused (SyncVectorEnv ignores them too) and must not be validated. The
            # rows still step (one native call) with zeros, and the reset replaces them.
            a = a.copy()
            a[start] = 0.0
        rep = self.driver.step(a)
        obs = rep["obs"].copy()
        reward = rep["reward"].copy()
        terminated = rep["terminated"].copy()
        self._steps += 1
        truncated = rep["time_up"] & ~terminated
        if self.max_episode_steps is not None:
            # As gymnasium's TimeLimit: truncated at the limit even if also terminated.
            truncated |= self._steps >= self.max_episode_steps
        if start.any():
            idx = [int(i) for i in np.flatnonzero(start)]
            r2 = self.driver.reset(idx)
            for key in rep:
                if isinstance(rep[key], np.ndarray):
                    rep[key][idx] = r2[key]
                else:
                    for j, i in enumerate(idx):
                        rep[key][i] = r2[key][j]
            obs[idx] = r2["obs"]
            self._steps[idx] = 0
            reward[idx] = 0.0
            terminated[idx] = False
            truncated[idx] = False
        self._autoreset = terminated | truncated
        return self._obs(obs), reward, terminated, truncated, self.driver.vector_info(rep, start)


ENV_IDS = {"hover": "FlapMAV-Hover-v0", "track": "FlapMAV-Track-v0", "mission": "FlapMAV-Mission-v0"}


def _creator(task: str, cls: type[FlapMAVEnv] | type[FlapMAVVectorEnv]) -> Any:
    """The entry point of ``ENV_IDS[task]``: ``cls`` on that task. ``gym.make`` merges a
    caller's ``task=`` over the registered one, which built a Track env under the Hover id;
    a ``task`` other than the id's is refused."""

    def make(**kwargs: Any) -> Any:
        given = kwargs.pop("task", task)
        if given != task:
            other = f"; make {ENV_IDS[given]!r} instead" if given in ENV_IDS else ""
            raise InvalidConfigError(
                f"`task` = {given!r} disagrees with {ENV_IDS[task]!r}, whose task is {task!r}{other}"
            )
        return cls(task=task, **kwargs)

    make.metadata = cls.metadata  # type: ignore[attr-defined]  # (gym.make reads render modes here)
    return make


_hover_env, _hover_vector_env = _creator("hover", FlapMAVEnv), _creator("hover", FlapMAVVectorEnv)
_track_env, _track_vector_env = _creator("track", FlapMAVEnv), _creator("track", FlapMAVVectorEnv)
_mission_env, _mission_vector_env = _creator("mission", FlapMAVEnv), _creator("mission", FlapMAVVectorEnv)


def register_envs() -> None:
    """Register the FlapMAV ids with Gymnasium (done on ``import flapmav_env``)."""
    for task, env_id in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"flapmav_env.envs:_{task}_env",
            vector_entry_point=f"flapmav_env.envs:_{task}_vector_env",
            kwargs={"task": task},
        )
