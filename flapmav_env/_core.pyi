"""Type stub of the native module flapmav_env._core (built from rust/flapmav-py)."""

from collections.abc import Mapping, Sequence
from typing import Any, Literal, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "INPUT_NAMES",
    "STATE_NAMES",
    "Batch",
    "ControllerBank",
    "EnvCore",
    "VehicleParams",
    "__version__",
    "averaging_constants",
    "bessel_integrals",
    "climb_stability",
    "control_effectiveness",
    "control_jacobian",
    "cycle_average",
    "fly_missions",
    "hover_limit_cycle",
    "lane_code",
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

__version__: str
STATE_NAMES: list[str]
INPUT_NAMES: list[str]

_F64 = npt.NDArray[np.float64]

@final
class VehicleParams:
    """One vehicle's physical parameters (SI units). Keyword-only; unknown or
    out-of-range fields raise ``InvalidParameterError`` naming the field."""

    def __new__(
        cls,
        *,
        mass_kg: float = ...,
        gravity_m_s2: float = ...,
        air_density_kg_m3: float = ...,
        alpha_deg: float = ...,
        cl_scale: float = ...,
        cd_scale: float = ...,
        chord_m: float = ...,
        chord_station_m: float = ...,
        wing_length_m: float = ...,
        body_width_m: float = ...,
        root_dx_right_m: float = ...,
        root_dx_left_m: float = ...,
        root_dz_right_m: float = ...,
        root_dz_left_m: float = ...,
        inertia_xx_kg_m2: float = ...,
        inertia_yy_kg_m2: float = ...,
        inertia_zz_kg_m2: float = ...,
        patch_width_rad: float = ...,
    ) -> VehicleParams: ...
    @staticmethod
    def nominal() -> VehicleParams: ...
    @staticmethod
    def perturbed() -> VehicleParams: ...
    @staticmethod
    def field_names() -> list[str]: ...
    def replace(self, **kwargs: float) -> VehicleParams: ...
    def to_dict(self) -> dict[str, float]: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, float]]]: ...
    def __eq__(self, other: object, /) -> bool: ...
    @property
    def mass_kg(self) -> float: ...
    @property
    def gravity_m_s2(self) -> float: ...
    @property
    def air_density_kg_m3(self) -> float: ...
    @property
    def alpha_deg(self) -> float: ...
    @property
    def cl_scale(self) -> float: ...
    @property
    def cd_scale(self) -> float: ...
    @property
    def chord_m(self) -> float: ...
    @property
    def chord_station_m(self) -> float: ...
    @property
    def wing_length_m(self) -> float: ...
    @property
    def body_width_m(self) -> float: ...
    @property
    def root_dx_right_m(self) -> float: ...
    @property
    def root_dx_left_m(self) -> float: ...
    @property
    def root_dz_right_m(self) -> float: ...
    @property
    def root_dz_left_m(self) -> float: ...
    @property
    def inertia_xx_kg_m2(self) -> float: ...
    @property
    def inertia_yy_kg_m2(self) -> float: ...
    @property
    def inertia_zz_kg_m2(self) -> float: ...
    @property
    def patch_width_rad(self) -> float: ...
    def lift_coefficient(self) -> float: ...
    def drag_coefficient(self) -> float: ...
    def k_lift(self) -> float: ...
    def k_drag(self) -> float: ...
    def area_moment_m4(self) -> float: ...
    def x_cp_m(self) -> float: ...
    def y_cp_m(self) -> float: ...
    def omega_star_rad_s(self) -> float: ...
    def omega_star_hz(self) -> float: ...
    def weight_n(self) -> float: ...

@final
class Batch:
    """N vehicles stepped together (GIL released, parallel over vehicles)."""

    def __new__(
        cls,
        params: VehicleParams | Sequence[VehicleParams],
        *,
        num_vehicles: int | None = None,
        initial_state: _F64 | None = None,
        steps_per_beat: int | None = None,
        integrator: Literal["impulse_rk4", "rk4", "frame_split"] = "impulse_rk4",
        stroke_rule: Literal["physical", "thesis"] = "physical",
        fidelity: Literal["blade_element", "averaged"] = "blade_element",
        num_threads: int | None = None,
    ) -> Batch: ...
    @property
    def num_vehicles(self) -> int: ...
    def __len__(self) -> int: ...
    @property
    def steps_per_beat(self) -> int: ...
    @property
    def integrator(self) -> str: ...
    @property
    def fidelity(self) -> str: ...
    @property
    def stroke_rule(self) -> str: ...
    @property
    def params(self) -> list[VehicleParams]: ...
    def set_inputs(self, inputs: _F64) -> None: ...
    @property
    def inputs(self) -> _F64: ...
    @property
    def active_inputs(self) -> _F64: ...
    def set_carriers(self, carriers_rad_s: _F64) -> None: ...
    @property
    def carriers_rad_s(self) -> _F64: ...
    @property
    def states(self) -> _F64: ...
    def set_states(self, states: _F64) -> None: ...
    def reset(self, states: _F64, indices: Sequence[int] | None = None) -> None: ...
    def set_vehicle_params(self, index: int, params: VehicleParams) -> None: ...
    def step(self, num_beats: int = 1) -> None:
        """Advance every vehicle by ``num_beats`` cycles of its *right* wing (GIL released).

        A vehicle's beat lasts 2π/(ω0(1 + uRW)), so with different phase rates the
        vehicles' times differ afterwards; :meth:`advance` stops all at one time.
        A long call runs in pieces of ~1e7 vehicle-steps (the same bits as one call)
        and stops at Ctrl-C with ``KeyboardInterrupt`` between pieces."""
    def advance(self, duration_s: float) -> None:
        """Advance every vehicle by ``duration_s`` seconds (GIL released).

        Like :meth:`step`, a long call runs in pieces (the same bits as one call) and
        stops at Ctrl-C with ``KeyboardInterrupt``, leaving each vehicle where it
        stands: at its end time or at a right-wing cycle end before it."""
    def step_recorded(self, num_beats: int, samples_per_beat: int = 32) -> tuple[_F64, _F64]:
        """:meth:`step`, sampling ``samples_per_beat`` equally spaced right-wing phases per cycle:
        (times (N, M), states (N, M, 12)), M = num_beats·samples_per_beat; NaN where diverged.
        Like :meth:`step`, a long call runs in pieces (the same samples as one call) and
        stops at Ctrl-C with ``KeyboardInterrupt`` between them, leaving each vehicle at the
        right-wing cycle end of the last finished piece; the samples taken are lost."""
    @property
    def time_s(self) -> _F64: ...
    @property
    def wing_phases_rad(self) -> _F64: ...
    @property
    def wing_cycles(self) -> npt.NDArray[np.uint64]: ...
    @property
    def diverged(self) -> npt.NDArray[np.bool_]: ...
    @property
    def divergence_reasons(self) -> list[str | None]: ...
    @property
    def last_beat_mean(self) -> _F64:
        """Mean state over each vehicle's last completed right-wing cycle (N, 12), exact
        for the integrated solution; a NaN row for a vehicle that has completed none (not
        yet, or diverged in its first beat: see ``diverged``)."""

def hover_limit_cycle(
    params: VehicleParams,
    carrier_rad_s: float | None = None,
    stroke_rule: Literal["physical", "thesis"] = "physical",
) -> _F64: ...
def wing_loads(
    params: VehicleParams,
    wing: Literal["right", "left", "R", "L"],
    lambda_rad: float,
    a1: float,
    a2: float,
    u: float,
    carrier_rad_s: float,
    stroke_rule: Literal["physical", "thesis"] = "physical",
) -> tuple[_F64, float, float, int]: ...
def cycle_average(
    params: VehicleParams,
    wing: Literal["right", "left", "R", "L"],
    a1: float,
    a2: float,
    u: float,
    carrier_rad_s: float,
    method: Literal["numeric", "closed_form"] = "numeric",
    stroke_rule: Literal["physical", "thesis"] = "physical",
) -> _F64: ...
def averaging_constants() -> dict[str, float]: ...
def bessel_integrals(a: float) -> dict[str, float]: ...
def control_effectiveness(params: VehicleParams, carrier_rad_s: float | None = None) -> _F64: ...
def control_jacobian(params: VehicleParams, inputs: _F64, carrier_rad_s: float | None = None) -> _F64: ...
def linear_cdm(params: VehicleParams, carrier_rad_s: float | None = None) -> tuple[_F64, _F64]: ...
def nonlinear_cdm(
    params: VehicleParams, state: _F64, inputs: _F64, carrier_rad_s: float | None = None
) -> _F64: ...
def output_selection(
    params: VehicleParams, outputs: Sequence[str], carrier_rad_s: float | None = None
) -> dict[str, Any]: ...
def thesis_output_cases() -> list[list[str]]: ...
def normal_form(params: VehicleParams, carrier_rad_s: float | None = None) -> dict[str, Any]: ...
def fly_missions(flights: Sequence[dict[str, Any]], num_threads: int | None = None) -> list[dict[str, Any]]:
    """Fly one closed-loop flight per option dict, in parallel with the GIL released;
    Ctrl-C stops every flight at its next wingbeat (``KeyboardInterrupt``). Recorded
    flights whose logs would not fit in the available memory raise MemoryError before
    any is flown."""
    ...

def lqi_gains(params: VehicleParams | None = None) -> dict[str, Any]: ...
def climb_stability(
    speeds: Sequence[float], params: VehicleParams | None = None
) -> tuple[float | None, list[float]]: ...
def thesis_mission_schedule() -> list[tuple[float, list[float]]]: ...

@final
class EnvCore:
    """The RL task over N episodes (see flapmav_env.envs)."""

    def __new__(
        cls,
        num_envs: int,
        *,
        control: Literal["direct", "residual"] = "residual",
        duration_s: float = 10.0,
        wingbeats_per_step: int = 1,
        residual_scale: float | Sequence[float] | None = None,
        prefilter: Literal["gentle", "thesis"] = "gentle",
        measurement: Literal["lag_compensated", "beat_mean", "instantaneous"] = "lag_compensated",
        timing: Literal["right_wing", "per_wing"] = "right_wing",
        y_law: Literal["printed", "lqr"] = "printed",
        design: VehicleParams | None = None,
        fidelity: Literal["blade_element", "averaged"] = "blade_element",
        steps_per_beat: int | None = None,
        integrator: Literal["impulse_rk4", "rk4", "frame_split"] = "impulse_rk4",
        stroke_rule: Literal["physical", "thesis"] = "physical",
        max_position_error_m: float = 1.0,
        reward: Mapping[str, float] | None = None,
        num_threads: int | None = None,
    ) -> EnvCore: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def carrier_rad_s(self) -> float: ...
    @property
    def direct_map(self) -> tuple[_F64, _F64]: ...
    def reset(
        self,
        indices: Sequence[int],
        params: Sequence[VehicleParams],
        initial_states: _F64,
        schedules: Sequence[Sequence[tuple[float, Sequence[float]]]],
    ) -> dict[str, Any]: ...
    def step(self, action: npt.NDArray[np.float32] | _F64) -> dict[str, Any]:
        """Step every env; every slot must have been reset once (else
        ``InvalidConfigError``)."""
    def reports(self) -> dict[str, Any]: ...

@final
class ControllerBank:
    """N thesis controllers used as a policy."""

    def __new__(
        cls,
        num_envs: int,
        *,
        prefilter: Literal["gentle", "thesis"] = "gentle",
        measurement: Literal["lag_compensated", "beat_mean", "instantaneous"] = "lag_compensated",
        y_law: Literal["printed", "lqr"] = "printed",
        design: VehicleParams | None = None,
    ) -> ControllerBank: ...
    def reset(self, index: int, first_command: Sequence[float]) -> None: ...
    def act(self, measured: _F64, commands: _F64, times: _F64) -> _F64:
        """One update of every controller; each controller's times must not decrease
        nor jump by more than 1e4 s between updates (its prefilters integrate the gap,
        with the GIL released: a second thread's call raises ConcurrentUseError). A long
        gap stops at Ctrl-C (``KeyboardInterrupt``), changing no controller."""
        ...

def vehicle_size_bytes() -> int: ...
def lane_code() -> str:
    """The lockstep lane code this CPU runs, e.g. "AVX2 + FMA, 4 lanes"."""
    ...
