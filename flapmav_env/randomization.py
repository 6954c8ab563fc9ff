"""Randomised parametric uncertainty of the vehicle (``randomize=`` of the envs).

A :class:`Randomization` is a typed, immutable description of the distributions
each episode draws from, at reset, with the env's own seeded generator:

- parameters, each uniform in ``nominal · (1 ± rel)`` (or ``nominal ± abs``):
  mass, angle of attack α, lift and drag coefficient scales, pitch/roll/yaw inertia
  (one common scale), wing-root offsets Δx, Δz (absolute, both wings alike), and the
  patch width ε (an absolute range);
- initial-state offsets added to the hover limit cycle (position, attitude,
  velocity, rates, each uniform in ± the given amplitude).

The controller keeps its own design model (``design``, nominal unless asked
otherwise), so it faces the mismatch, as in thesis Sec. 7.2.

Presets: ``None`` / ``"none"`` (nominal vehicle), ``"thesis_perturbed"`` (nominal
plant, controller designed on m − 30 %, α − 20 %), ``"default"`` (training
distribution: m ± 30 %, α ± 20 %, CL/CD ± 10 %, ε ∈ [0.05, 0.15]; initial offsets
± 1 cm, ± 0.002 rad, ± 1 mm/s, ± 0.01 rad/s: the thesis z–θ loop tolerates little
more, since η = q − b5·w amplifies a body-z (ventral) velocity offset by b5 = 77 /m). Inertia and
wing-root offsets are available but not in the preset: a root Δz of 0.5 mm alone
needs a steady amplitude split beyond the patch's reversal limit.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from flapmav_env._core import VehicleParams
from flapmav_env.errors import InvalidConfigError

__all__ = ["PRESETS", "Randomization", "resolve"]


# Upper bounds other than the default ones (0.9 for *_rel, 1 otherwise): the wing-root
# offsets are added to the base vehicle's (±5 mm, ±4 mm), so their ranges stay at the
# vehicle's scale and every draw is a valid vehicle.
_LIMITS = {"root_dx_m": 0.01, "root_dz_m": 0.01}


def _as_float(x: Any) -> float:
    """`x` as a float; inf for an integer too large for one (so the range check names it)."""
    try:
        return float(x)
    except OverflowError:
        return math.inf


@dataclass(frozen=True)
class Randomization:
    """Distributions of one episode's vehicle and initial state (see module doc)."""

    mass_rel: float = 0.0
    """Mass uniform in m·(1 ± mass_rel)."""
    alpha_rel: float = 0.0
    """Angle of attack uniform in α·(1 ± alpha_rel)."""
    cl_rel: float = 0.0
    """Lift-coefficient scale uniform in 1 ± cl_rel."""
    cd_rel: float = 0.0
    """Drag-coefficient scale uniform in 1 ± cd_rel."""
    inertia_rel: float = 0.0
    """All three inertias scaled by one factor uniform in 1 ± inertia_rel."""
    root_dx_m: float = 0.0
    """Wing-root Δx offset uniform in ± root_dx_m (m), both wings."""
    root_dz_m: float = 0.0
    """Wing-root Δz offset uniform in ± root_dz_m (m), both wings."""
    eps_range_rad: tuple[float, float] | None = None
    """Patch width ε uniform in this range (rad); None keeps the base vehicle's ε."""
    position_m: float = 0.0
    """Initial position offset, each axis uniform in ± position_m (m)."""
    attitude_rad: float = 0.0
    """Initial Euler-angle offsets, uniform in ± attitude_rad (rad)."""
    velocity_m_s: float = 0.0
    """Initial body-velocity offsets, uniform in ± velocity_m_s (m/s)."""
    rate_rad_s: float = 0.0
    """Initial body-rate offsets, uniform in ± rate_rad_s (rad/s)."""
    design: str = "nominal"
    """Controller design model: "nominal", "thesis_perturbed" (m − 30 %, α − 20 %) or "true"."""
    mass_scale: float = 1.0
    """Fixed factor on the base mass before the random draw (robustness grids)."""
    alpha_scale: float = 1.0
    """Fixed factor on the base angle of attack before the random draw."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("eps_range_rad", "design"):
                continue
            # Any real number (NumPy scalars too, not bool), stored as a float.
            if isinstance(v, numbers.Real) and not isinstance(v, bool):
                v = _as_float(v)
                object.__setattr__(self, f.name, v)
            if f.name in ("mass_scale", "alpha_scale"):
                if not (isinstance(v, float) and np.isfinite(v) and 0.1 <= v <= 3.0):
                    raise InvalidConfigError(f"randomization `{f.name}` = {v!r}: allowed [0.1, 3]")
                continue
            limit = _LIMITS.get(f.name, 0.9 if f.name.endswith("_rel") else 1.0)
            if not (isinstance(v, float) and np.isfinite(v) and 0.0 <= v <= limit):
                raise InvalidConfigError(f"randomization `{f.name}` = {v!r}: allowed [0, {limit}]")
        if self.eps_range_rad is not None:
            r = self.eps_range_rad
            ok = (
                isinstance(r, tuple | list | np.ndarray)
                and len(r) == 2
                and all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in r)
                and all(np.isfinite(_as_float(x)) for x in r)
                and 0.0 <= r[0] <= r[1] <= np.pi / 4
            )
            if not ok:
                raise InvalidConfigError(
                    f"randomization `eps_range_rad` = {r!r}: need a pair (lo, hi) with 0 <= lo <= hi <= pi/4"
                )
            # Stored as a tuple of floats (keeps the frozen dataclass hashable).
            object.__setattr__(self, "eps_range_rad", (float(r[0]), float(r[1])))
        if self.design not in ("nominal", "thesis_perturbed", "true"):
            raise InvalidConfigError(
                f"randomization `design` = {self.design!r}: allowed 'nominal', 'thesis_perturbed', 'true'"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def design_params(self) -> VehicleParams:
        """The controller's model when ``design`` is not "true"."""
        return VehicleParams.perturbed() if self.design == "thesis_perturbed" else VehicleParams.nominal()

    def sample(self, rng: np.random.Generator, base: VehicleParams) -> tuple[VehicleParams, np.ndarray]:
        """Draw one vehicle and an initial-state offset (12,), in a fixed order."""

        def sym(rel: float) -> float:
            return float(rng.uniform(-rel, rel)) if rel > 0 else 0.0

        fields_: dict[str, float] = {
            "mass_kg": base.mass_kg * self.mass_scale * (1 + sym(self.mass_rel)),
            "alpha_deg": min(89.0, base.alpha_deg * self.alpha_scale * (1 + sym(self.alpha_rel))),
            "cl_scale": base.cl_scale * (1 + sym(self.cl_rel)),
            "cd_scale": base.cd_scale * (1 + sym(self.cd_rel)),
        }
        s = 1 + sym(self.inertia_rel)
        fields_["inertia_xx_kg_m2"] = base.inertia_xx_kg_m2 * s
        fields_["inertia_yy_kg_m2"] = base.inertia_yy_kg_m2 * s
        fields_["inertia_zz_kg_m2"] = base.inertia_zz_kg_m2 * s
        dx, dz = sym(self.root_dx_m), sym(self.root_dz_m)
        fields_["root_dx_right_m"] = base.root_dx_right_m + dx
        fields_["root_dx_left_m"] = base.root_dx_left_m + dx
        fields_["root_dz_right_m"] = base.root_dz_right_m + dz
        fields_["root_dz_left_m"] = base.root_dz_left_m + dz
        if self.eps_range_rad is not None:
            lo, hi = self.eps_range_rad
            fields_["patch_width_rad"] = float(rng.uniform(lo, hi)) if hi > lo else lo
        params = base.replace(**fields_)
        amp = np.repeat([self.position_m, self.attitude_rad, self.velocity_m_s, self.rate_rad_s], 3)
        offset = rng.uniform(-1.0, 1.0, 12) * amp
        return params, offset


PRESETS: dict[str, Randomization] = {
    "none": Randomization(),
    "thesis_perturbed": Randomization(design="thesis_perturbed"),
    "default": Randomization(
        mass_rel=0.3,
        alpha_rel=0.2,
        cl_rel=0.1,
        cd_rel=0.1,
        eps_range_rad=(0.05, 0.15),
        position_m=0.01,
        attitude_rad=0.002,
        velocity_m_s=0.001,
        rate_rad_s=0.01,
    ),
}


def resolve(randomize: Randomization | str | None) -> Randomization:
    """The config for an env's ``randomize=`` argument."""
    if randomize is None:
        return PRESETS["none"]
    if isinstance(randomize, Randomization):
        return randomize
    if isinstance(randomize, str) and randomize in PRESETS:
        return PRESETS[randomize]
    raise InvalidConfigError(
        f"`randomize` must be None, a Randomization or one of {sorted(PRESETS)}; got {randomize!r}"
    )
