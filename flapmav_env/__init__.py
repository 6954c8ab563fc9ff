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

from flapmav_env import _core, errors
from flapmav_env._core import (
    INPUT_NAMES,
    STATE_NAMES,
    Batch,
    ControllerBank,
    EnvCore,
    VehicleParams,
    __version__,
)
from flapmav_env.envs import FlapMAVEnv, FlapMAVVectorEnv, register_envs
from flapmav_env.errors import FlapMAVError
from flapmav_env.errors import named_argument_types as _named
from flapmav_env.policies import LQIPolicy
from flapmav_env.randomization import Randomization

# The native functions, with a wrong argument type named in a DTypeError.
averaging_constants = _named(_core.averaging_constants)
bessel_integrals = _named(_core.bessel_integrals)
climb_stability = _named(_core.climb_stability)
control_effectiveness = _named(_core.control_effectiveness)
control_jacobian = _named(_core.control_jacobian)
cycle_average = _named(_core.cycle_average)
fly_missions = _named(_core.fly_missions)
hover_limit_cycle = _named(_core.hover_limit_cycle)
linear_cdm = _named(_core.linear_cdm)
lqi_gains = _named(_core.lqi_gains)
nonlinear_cdm = _named(_core.nonlinear_cdm)
normal_form = _named(_core.normal_form)
output_selection = _named(_core.output_selection)
thesis_mission_schedule = _named(_core.thesis_mission_schedule)
thesis_output_cases = _named(_core.thesis_output_cases)
vehicle_size_bytes = _named(_core.vehicle_size_bytes)
wing_loads = _named(_core.wing_loads)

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
