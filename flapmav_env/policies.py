"""The thesis LQI controller (Sec. 6.3) as a policy for ``control="direct"`` envs.

:class:`LQIPolicy` keeps one controller per env (prefilters and integrators, in
Rust) and acts on what a real controller has: the measured state, the command and
the time, all in the env's ``info``. Fed the same values, it computes exactly the
inputs the env's residual base computes, so "LQI in direct mode" and "LQI + zero
residual" fly the same trajectory (to the rounding of mapping inputs to actions) at
one wingbeat per step. With ``wingbeats_per_step`` = k > 1 they differ: the residual
env updates its base every wingbeat, while a direct env holds the policy's inputs for
k beats (a k-beat zero-order hold the LQI tolerates poorly); the policy warns.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from flapmav_env._core import ControllerBank
from flapmav_env.errors import DTypeError, InvalidConfigError, InvalidInputError, ShapeError

_INFO_KEYS = ("episode_start", "first_command", "measured_state", "command", "time_s")


class LQIPolicy:
    """Stateful thesis controller over one env (arrays of shape (6,)), the native
    vector env or the SB3 adapter (arrays (N, 6)); reset with the episode through
    ``info["episode_start"]``. ``info`` is the env's info: a dict, or for the SB3
    adapter its list of per-env dicts (``reset_infos`` after ``reset()``)."""

    def __init__(self, env: Any) -> None:
        driver = getattr(env, "driver", None) or getattr(getattr(env, "unwrapped", None), "driver", None)
        if driver is None:
            raise DTypeError(
                f"`env` must be a FlapMAV env, got {type(env).__name__}: a single env, the native vector env "
                "(gym.make_vec(..., vectorization_mode='vector_entry_point')) or "
                "flapmav_env.sb3.FlapMAVVecEnv; Gymnasium's sync/async vector envs hide it"
            )
        if driver.control != "direct":
            raise InvalidConfigError(
                f"`env` must have control='direct' for LQIPolicy, got control={driver.control!r} "
                "(in residual mode the thesis controller is the env's base: use the zero action)"
            )
        if driver.randomization.design == "true":
            # (The env designs each episode's controller on the drawn vehicle; this
            # policy's bank is designed once.)
            raise InvalidConfigError(
                "LQIPolicy cannot follow randomization design='true' (a controller designed on "
                "each episode's drawn vehicle): use the residual env's zero action"
            )
        if driver.timing != "right_wing":
            warnings.warn(
                f"LQIPolicy acts once per step; with timing={driver.timing!r} the env's controller "
                "also updates inside the step (at the left wing's cycle start), which a direct-mode "
                "policy cannot follow: use the residual env's zero action for per-wing timing",
                stacklevel=2,
            )
        if driver.wingbeats_per_step != 1:
            warnings.warn(
                f"LQIPolicy in a direct env with wingbeats_per_step={driver.wingbeats_per_step} holds "
                "the LQI's inputs for that many wingbeats; the residual env's zero action, which "
                "updates the LQI every wingbeat, is the thesis controller",
                stacklevel=2,
            )
        self.num_envs = driver.num_envs
        self.vector = self.num_envs > 1 or hasattr(env, "num_envs")
        self.bank = ControllerBank(
            self.num_envs, prefilter=driver.prefilter, measurement=driver.measurement, design=driver.design
        )
        center, half = driver.core.direct_map
        self.center, self.half = center, half

    def _rows(self, info: dict[str, Any], key: str, width: int | None) -> np.ndarray:
        """`info[key]` as float64 rows (N, width), or (N,) for width None; one env's
        unbatched value ((width,) or a scalar) is accepted when N = 1."""
        if key not in info:
            raise InvalidInputError(
                f"`info` has no key {key!r}: LQIPolicy needs the env's info (keys {', '.join(_INFO_KEYS)})"
            )
        try:
            a = np.asarray(info[key], dtype=np.float64)
        except (TypeError, ValueError):
            raise DTypeError(f"`info[{key!r}]` must be numeric, got {type(info[key]).__name__}") from None
        n = self.num_envs
        shape = (n,) if width is None else (n, width)
        if a.shape != shape and not (n == 1 and a.shape == shape[1:]):
            want = f"{shape}" + (f" or {shape[1:]}" if n == 1 else "")
            raise ShapeError(f"`info[{key!r}]` must have shape {want}, got {a.shape}")
        return a.reshape(shape)

    def _merged(self, infos: Sequence[dict[str, Any]]) -> dict[str, Any]:
        """SB3's per-env infos as one dict of rows (a finished env's row is the new episode's)."""
        if len(infos) != self.num_envs:
            # (tests/test_envs.py matches this message exactly.)
            raise ShapeError(f"expected {self.num_envs} infos, got {len(infos)}")
        rows = []
        for i, d in enumerate(infos):
            if not isinstance(d, dict):
                raise DTypeError(f"`info[{i}]` must be a dict (the env's info), got {type(d).__name__}")
            d = d.get("reset_info", d)
            missing = [k for k in _INFO_KEYS if k not in d]
            if missing:
                raise InvalidInputError(
                    f"`info[{i}]` has no key {missing[0]!r}: LQIPolicy needs the env's info "
                    f"(keys {', '.join(_INFO_KEYS)})"
                )
            rows.append(d)
        merged = {}
        for k in _INFO_KEYS:
            try:
                merged[k] = np.array([r[k] for r in rows])
            except ValueError:  # ragged rows
                raise ShapeError(f"`info[i][{k!r}]` must have the same shape in every env") from None
        return merged

    def inputs(self, info: dict[str, Any] | Sequence[dict[str, Any]]) -> np.ndarray:
        """Physical inputs (N, 6) of the thesis controller for this info."""
        if isinstance(info, str | bytes) or not isinstance(info, dict | Sequence):
            raise DTypeError(
                f"`info` must be the env's info dict (or the SB3 adapter's list of them), "
                f"got {type(info).__name__}"
            )
        if not isinstance(info, dict):
            info = self._merged(info)
        start = self._rows(info, "episode_start", None).astype(bool)
        first = self._rows(info, "first_command", 4)
        measured = self._rows(info, "measured_state", 12)
        command = self._rows(info, "command", 4)
        times = self._rows(info, "time_s", None)
        for i in np.flatnonzero(start):
            self.bank.reset(int(i), [float(v) for v in first[i]])
        return self.bank.act(measured, command, times)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | Sequence[dict[str, Any]]) -> np.ndarray:
        """Direct-mode action (float64, in [-1, 1]) for the current step."""
        a = (self.inputs(info) - self.center) / self.half
        return a if self.vector else a[0]
