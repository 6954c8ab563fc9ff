"""The thesis LQI controller (Sec. 6.3) as a policy for ``control="direct"`` envs.

:class:`LQIPolicy` keeps one controller per env (prefilters and integrators, in
Rust) and acts on what a real controller has: the measured state, the command and
the time, all in the env's ``info``. Fed the same values, it computes exactly the
inputs the env's residual base computes, so "LQI in direct mode" and "LQI + zero
residual" fly the same trajectory (to the rounding of mapping inputs to actions).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flapmav_env._core import ControllerBank


class LQIPolicy:
    """Stateful thesis controller over one env (arrays of shape (6,)) or a vector
    env (arrays (N, 6)); reset with the episode through ``info["episode_start"]``."""

    def __init__(self, env: Any) -> None:
        driver = getattr(env, "driver", None) or getattr(getattr(env, "unwrapped", None), "driver", None)
        if driver is None:
            raise TypeError("LQIPolicy needs a FlapMAV env (single, vector or SB3 adapter)")
        if driver.control != "direct":
            raise ValueError(
                "LQIPolicy acts on control='direct' envs (in residual mode the base is built in)"
            )
        self.num_envs = driver.num_envs
        self.vector = self.num_envs > 1 or hasattr(env, "num_envs")
        self.bank = ControllerBank(
            self.num_envs, prefilter=driver.prefilter, measurement=driver.measurement, design=driver.design
        )
        center, half = driver.core.direct_map
        self.center, self.half = center, half

    def _rows(self, info: dict[str, Any], key: str, width: int) -> np.ndarray:
        return np.asarray(info[key], dtype=np.float64).reshape(self.num_envs, width)

    def inputs(self, info: dict[str, Any]) -> np.ndarray:
        """Physical inputs (N, 6) of the thesis controller for this info."""
        start = np.asarray(info["episode_start"], dtype=bool).reshape(self.num_envs)
        first = self._rows(info, "first_command", 4)
        for i in np.flatnonzero(start):
            self.bank.reset(int(i), [float(v) for v in first[i]])
        return self.bank.act(
            self._rows(info, "measured_state", 12),
            self._rows(info, "command", 4),
            np.asarray(info["time_s"], dtype=np.float64).reshape(self.num_envs),
        )

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Direct-mode action (float64, in [-1, 1]) for the current step."""
        a = (self.inputs(info) - self.center) / self.half
        return a if self.vector else a[0]
