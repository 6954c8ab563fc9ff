"""The chapter-7 mission flown by the thesis controller (Sec. 6.3, Ch. 7).

:func:`fly_mission` flies one closed-loop flight and returns its metrics and
time histories; :func:`fly_missions` flies many in parallel in Rust. Options
(all keyword, defaults in brackets):

- ``case``: ``"nominal"`` [default] or ``"perturbed"`` (nominal plant, controller
  designed on m − 30 %, α − 20 %: carrier 207.45 Hz, Sec. 7.2); ``plant`` and
  ``design`` (:class:`~flapmav_env.VehicleParams`) override either model;
- ``fidelity``: ``"blade_element"`` [truth model] or ``"averaged"``;
- ``eps``: the plant's patch width ε (rad) [0.1];
- ``prefilter``: ``"gentle"`` [ω_x = ω_z = 0.5] or ``"thesis"`` (Table 6.1);
- ``measurement``: ``"lag_compensated"`` [default], ``"beat_mean"``, ``"instantaneous"``;
- ``timing``: ``"per_wing"`` [an update at each wing's own cycle start] or
  ``"right_wing"`` (one update per right-wing cycle);
- ``y_law``: ``"printed"`` [Λ2 = (y⁽⁴⁾_ref − Ky e_y)/g] or ``"lqr"``;
- ``integrator`` [``"impulse_rk4"``], ``"rk4"`` or ``"frame_split"``; ``steps_per_beat``
  [the integrator's: 20 / 80 / 6], ``stroke_rule`` [``"physical"``], ``duration_s`` [120],
  ``schedule`` (list of ``(t_s, [x_d, y_d, z_d, phi_d])``, default the thesis
  mission), ``initial_state`` (12 floats; default the hover limit cycle),
  ``phase_rate_max`` [0.9], ``record`` [True].

A result holds per-axis ``max_abs_error`` and ``rms_error``, ``max_abs_pitch_rad``,
``lost`` / ``lost_at_s`` / ``lost_reason``, the applied inputs' ``input_min`` /
``input_max`` / ``input_mean``, ``saturation_fraction``, ``updates``, ``flown_s``,
``carrier_hz`` and (if recorded) ``log``. A flight that ended before its first
controller update (shorter than the first wingbeat of a beat-mean measurement, or
diverged at once) reports ``updates = 0`` and None for the errors, pitch and inputs.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from flapmav_env._core import fly_missions as _fly_missions
from flapmav_env.errors import DTypeError, FlapMAVError

AXES = ("x", "y", "z", "phi")
THESIS_ENVELOPE = {"x": 0.1, "y": 0.05, "z": 0.15, "phi": 0.01, "theta": 0.04}
"""Tracking envelopes of Figs. 7.4 / 7.11 (m, m, m, rad; |θ| in rad)."""


def fly_missions(
    flights: Sequence[Mapping[str, Any]], num_threads: int | None = None
) -> list[dict[str, Any]]:
    """Fly several flights in parallel; one option mapping per flight (see module doc).
    An error names the flight (``flights[i]``)."""
    if isinstance(flights, str | bytes | Mapping) or not isinstance(flights, Sequence):
        raise DTypeError(f"`flights` must be a sequence of option dicts, got {type(flights).__name__}")
    for i, f in enumerate(flights):
        if not isinstance(f, Mapping):
            raise DTypeError(f"`flights[{i}]` must be a dict of options, got {type(f).__name__}")
    return _fly_missions([dict(f) for f in flights], num_threads)


def fly_mission(**options: Any) -> dict[str, Any]:
    """Fly one flight (options in the module doc); returns metrics and ``log``."""
    try:
        return fly_missions([options])[0]
    except FlapMAVError as e:
        # One flight: the list index the batch call adds would only confuse.
        message = str(e)
        if message.startswith("flights[0]: "):
            raise type(e)(message.removeprefix("flights[0]: ")) from None
        raise


def summary(result: dict[str, Any]) -> dict[str, Any]:
    """The machine-readable part of a result (no time histories)."""
    return {k: v for k, v in result.items() if k != "log"}


def format_table(rows: Sequence[tuple[str, dict[str, Any]]]) -> str:
    """A text table of max / RMS errors per axis for labelled results."""
    head = f"{'flight':34s} " + " ".join(f"{'max|e_' + a + '|':>10s} {'rms':>9s}" for a in AXES)
    head += f" {'max|θ|':>8s}  outcome"
    lines = [head, "-" * len(head)]
    for label, r in rows:
        cells = " ".join(f"{_cell(r['max_abs_error'][a], 10)} {_cell(r['rms_error'][a], 9)}" for a in AXES)
        outcome = f"lost at {r['lost_at_s']:.2f} s ({r['lost_reason']})" if r["lost"] else "completed"
        if r["updates"] == 0:
            outcome += " (no controller update)"
        lines.append(f"{label:34s} {cells} {_cell(r['max_abs_pitch_rad'], 8)}  {outcome}")
    return "\n".join(lines)


def _cell(v: float | None, width: int) -> str:
    return f"{'—':>{width}s}" if v is None else f"{v:{width}.4f}"


def to_json(result: dict[str, Any]) -> str:
    """JSON of a result's summary; NaN and infinite values become null (strict JSON)."""
    return json.dumps(jsonable(summary(result)), indent=2, allow_nan=False)


def jsonable(v: Any) -> Any:
    """`v` with arrays as lists and NaN/infinite floats as None (for strict JSON)."""
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
