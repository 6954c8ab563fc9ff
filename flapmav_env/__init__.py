"""flapmav_env: a Rust simulator and Gymnasium environment of an insect-scale
flapping-wing micro air vehicle (Vernekar 2012, Ohio State MS thesis).

The simulator core is the private native module ``flapmav_env._core``; this
package re-exports its public objects:

- :class:`VehicleParams`: one vehicle's physical parameters (SI units);
- :class:`Batch`: N vehicles stepped together (GIL released, parallel);
- :func:`hover_limit_cycle`, :func:`wing_loads`, :func:`cycle_average`;
- control-design models (Ch. 3–6.2): :func:`averaging_constants`,
  :func:`bessel_integrals`, :func:`control_effectiveness`, :func:`control_jacobian`,
  :func:`linear_cdm`, :func:`nonlinear_cdm`, :func:`output_selection`,
  :func:`thesis_output_cases`, :func:`normal_form`;
- the thesis controller (Sec. 6.3, Ch. 7): :func:`lqi_gains`, :func:`climb_stability`,
  :func:`thesis_mission_schedule`, :func:`fly_missions` (see :mod:`flapmav_env.mission`).

Frames, units and conventions: ``docs/model.md``.
"""

from __future__ import annotations

from flapmav_env import errors
from flapmav_env._core import (
    INPUT_NAMES,
    STATE_NAMES,
    Batch,
    ControllerBank,
    EnvCore,
    VehicleParams,
    __version__,
    averaging_constants,
    bessel_integrals,
    climb_stability,
    control_effectiveness,
    control_jacobian,
    cycle_average,
    fly_missions,
    hover_limit_cycle,
    linear_cdm,
    lqi_gains,
    nonlinear_cdm,
    normal_form,
    output_selection,
    thesis_mission_schedule,
    thesis_output_cases,
    vehicle_size_bytes,
    wing_loads,
)
from flapmav_env.envs import FlapMAVEnv, FlapMAVVectorEnv, register_envs
from flapmav_env.errors import FlapMAVError
from flapmav_env.policies import LQIPolicy
from flapmav_env.randomization import Randomization

register_envs()

TRIM_INPUTS: tuple[float, ...] = (0.0, 0.0, 0.5, 0.5, 0.5, 0.5)
"""Hover trim inputs [uRW, uLW, aRW1, aLW1, aRW2, aLW2]."""

__all__ = [
    "INPUT_NAMES",
    "STATE_NAMES",
    "TRIM_INPUTS",
    "Batch",
    "ControllerBank",
    "EnvCore",
    "FlapMAVEnv",
    "FlapMAVError",
    "FlapMAVVectorEnv",
    "LQIPolicy",
    "Randomization",
    "VehicleParams",
    "__version__",
    "averaging_constants",
    "bessel_integrals",
    "climb_stability",
    "control_effectiveness",
    "control_jacobian",
    "cycle_average",
    "errors",
    "fly_missions",
    "hover_limit_cycle",
    "linear_cdm",
    "lqi_gains",
    "nonlinear_cdm",
    "normal_form",
    "output_selection",
    "thesis_mission_schedule",
    "thesis_output_cases",
    "vehicle_size_bytes",
    "wing_loads",
]
