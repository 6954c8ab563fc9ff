"""Confirm a residual policy on draws that training and the report never see.

The comparison behind ``docs/envs.md``'s session-28 and session-29 tables: 4 000
Hover draws (seeds 7000000.. and 8000000.., 2 000 each) against the LQI of one
update timing, paired draw by draw, and the 32 validation missions (seeds
900000.., 60 s) that training's checkpoint selection reads::

    python -m baselines.confirm models/residual_ppo_hover
    python -m baselines.confirm RUN/ensemble --timing per_wing

The policy flies on the base of ``--timing`` (default: the policy's own).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from baselines.evaluate import EpisodeMetrics, load_policy, run_scenarios
from baselines.report import _paired

HOVER_SEEDS = (7_000_000, 8_000_000)
HOVER_DRAWS = 2_000
MISSION_SEED, MISSION_DRAWS, MISSION_DURATION_S = 900_000, 32, 60.0


@dataclass(frozen=True)
class Confirmation:
    """A policy against the LQI on the confirmation draws (position in m, heading in rad)."""

    lqi_rms_m: float
    policy_rms_m: float
    lqi_crashes: int
    policy_crashes: int
    draws: int
    lost_where_lqi_flies: int
    saved: int
    lqi_heading_both_fly_rad: float
    policy_heading_both_fly_rad: float
    missions_lost: int
    lqi_missions_lost: int

    @property
    def reduction(self) -> float:
        return 1.0 - self.policy_rms_m / self.lqi_rms_m

    def summary(self) -> str:
        return (
            f"RMS position LQI {self.lqi_rms_m * 1e3:.2f} mm, policy {self.policy_rms_m * 1e3:.2f} mm "
            f"(reduction {100 * self.reduction:.1f} %); "
            f"crashes LQI {100 * self.lqi_crashes / self.draws:.2f} %, "
            f"policy {100 * self.policy_crashes / self.draws:.2f} % ({self.policy_crashes} of {self.draws}); "
            f"lost where the LQI flies {self.lost_where_lqi_flies}, saved {self.saved}; RMS heading on the "
            f"draws both fly LQI {self.lqi_heading_both_fly_rad * 1e3:.2f} mrad, policy "
            f"{self.policy_heading_both_fly_rad * 1e3:.2f} mrad; validation missions lost: policy "
            f"{self.missions_lost}, LQI {self.lqi_missions_lost} of {MISSION_DRAWS}"
        )


def _joined(sets: list[EpisodeMetrics]) -> EpisodeMetrics:
    """The sets' episodes as one set, draw by draw (no histories)."""
    names = [f.name for f in fields(EpisodeMetrics) if f.name != "histories"]
    cols: dict[str, Any] = {f: np.concatenate([getattr(m, f) for m in sets]) for f in names}
    return EpisodeMetrics(**cols)


def confirm(policy_dir: str, timing: str | None = None) -> Confirmation:
    """Fly the policy in `policy_dir` and the LQI (both on `timing`'s base; None: the
    policy's own) on the confirmation draws, paired as the report pairs them."""
    policy = load_policy(policy_dir)
    kw: dict[str, Any] = {"timing": timing or policy.timing}
    lqi = _joined([run_scenarios("lqi", "hover", s, HOVER_DRAWS, "default", **kw) for s in HOVER_SEEDS])
    pol = _joined([run_scenarios(policy, "hover", s, HOVER_DRAWS, "default", **kw) for s in HOVER_SEEDS])
    paired = _paired(pol, lqi, seed=HOVER_SEEDS[0])

    def missions(p: Any) -> int:
        m = run_scenarios(
            p, "mission", MISSION_SEED, MISSION_DRAWS, "default", duration_s=MISSION_DURATION_S, **kw
        )
        return int(m.crashed.sum())

    return Confirmation(
        lqi_rms_m=float(lqi.rms_position.mean()),
        policy_rms_m=float(pol.rms_position.mean()),
        lqi_crashes=int(lqi.crashed.sum()),
        policy_crashes=int(pol.crashed.sum()),
        draws=len(lqi.crashed),
        lost_where_lqi_flies=paired["learned_crashes_where_lqi_survives"],
        saved=paired["lqi_crashes_where_learned_survives"],
        lqi_heading_both_fly_rad=paired["lqi_rms_phi_both_survive_rad"],
        policy_heading_both_fly_rad=paired["learned_rms_phi_both_survive_rad"],
        missions_lost=missions(policy),
        lqi_missions_lost=missions("lqi"),
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy", help="a policy directory (a run's ensemble/, best/ or models/...)")
    ap.add_argument(
        "--timing", choices=("right_wing", "per_wing"), help="the base's timing (default: the policy's)"
    )
    args = ap.parse_args(argv)
    print(confirm(args.policy, args.timing).summary())


if __name__ == "__main__":
    main()
