"""Evaluation of policies on seeded scenarios, through the Gymnasium vector env.

A *scenario set* is a task plus a list of episode seeds (each seed fixes one
uncertainty draw, initial offset and command schedule): env ``i`` of a
:class:`~flapmav_env.FlapMAVVectorEnv` reset with seed ``s0`` is seeded ``s0 + i``.
Every policy flies the same set, so results are paired draw by draw.

Policies:

- ``"lqi"``: the thesis controller alone (residual env with zero action, which is
  exactly the thesis controller);
- a :class:`LearnedPolicy` (SB3 model + saved observation normalisation) for a
  residual or a direct env;
- an :class:`EnsemblePolicy`: the mean action of several learned policies (a
  checkpoint ensemble, a directory with ``ensemble.json``).

:func:`load_policy` loads either from a directory.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.actor import Actor
from flapmav_env.envs import FlapMAVVectorEnv
from flapmav_env.randomization import Randomization

AXES = ("x", "y", "z", "phi")


@dataclass
class LearnedPolicy:
    """A trained SB3 policy with its observation normalisation (if any)."""

    path: Path
    control: str
    model: Any = field(repr=False)
    obs_mean: np.ndarray | None = None
    obs_var: np.ndarray | None = None
    residual_scale: tuple[float, ...] | None = None
    """The residual scales the policy was trained with (its env must use them)."""
    clip_obs: float = 10.0
    epsilon: float = 1e-8
    obs_mask: tuple[int, ...] = ()
    """Observation components the policy was trained without (zeroed before normalisation)."""
    timing: str = "right_wing"
    """The env timing the policy was trained with (its env must use it)."""

    @classmethod
    def load(cls, path: str | Path) -> LearnedPolicy:
        """Load ``model.zip`` (PPO or SAC), ``obs_norm.npz`` and ``config.json`` from a run dir."""
        import torch
        from stable_baselines3 import PPO, SAC

        torch.set_num_threads(1)
        p = Path(path)
        cfg = json.loads((p / "config.json").read_text())
        algo = {"ppo": PPO, "sac": SAC}[cfg["algo"]]
        model = algo.load(p / "model.zip", device="cpu")
        model.policy.set_training_mode(False)
        norm = p / "obs_norm.npz"
        mean = var = None
        clip = 10.0
        if norm.exists():
            d = np.load(norm)
            mean, var, clip = d["mean"], d["var"], float(d["clip_obs"])
        scale = tuple(cfg["residual_scale"]) if "residual_scale" in cfg else None
        return cls(
            p,
            cfg["control"],
            model,
            obs_mean=mean,
            obs_var=var,
            clip_obs=clip,
            residual_scale=scale,
            obs_mask=tuple(cfg.get("obs_mask", ())),
            timing=cfg.get("timing", "right_wing"),
        )

    def __post_init__(self) -> None:
        # A copy of the network's weights as they are now: load new weights by
        # building a new LearnedPolicy (LearnedPolicy.load).
        self._actor = Actor.from_policy(self.model.policy)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The network's input for env observations `obs`: masked and normalised as in
        training (SB3's VecNormalize), float64."""
        obs = np.asarray(obs, np.float64)
        if self.obs_mask:
            obs = obs.copy()
            obs[..., list(self.obs_mask)] = 0.0
        if self.obs_mean is not None and self.obs_var is not None:
            obs = np.clip(
                (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs, self.clip_obs
            )
        return obs

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action (``model.predict(..., deterministic=True)``'s function),
        computed in float64 by :class:`~baselines.actor.Actor`: the same bits for an
        observation whatever the batch and the torch build (torch's float32 products
        are neither); float32 like the env's action space."""
        return self._actor(self.normalize(obs)).astype(np.float32)


ENSEMBLE_FILE = "ensemble.json"
"""Marks a policy directory as an ensemble: ``{"members": [subdir, ...]}``."""


@dataclass
class EnsemblePolicy:
    """The mean action of several learned policies, each with its own observation
    normalisation (e.g. checkpoints of one run at different training stages: their
    errors differ, and averaging them keeps the gains while cutting the rare
    draws a single checkpoint loses; ``docs/envs.md``)."""

    path: Path
    members: list[LearnedPolicy]

    def __post_init__(self) -> None:
        if not self.members:
            raise ValueError(f"ensemble {self.path} has no members")
        paths = [m.path for m in self.members]
        if len(set(paths)) != len(paths):
            raise ValueError(f"ensemble {self.path} lists a member twice: {[str(q) for q in paths]}")
        kinds = {(m.control, m.residual_scale, m.timing) for m in self.members}
        if len(kinds) != 1:
            raise ValueError(
                f"ensemble {self.path}: members differ in control, residual_scale or timing: {kinds}"
            )

    @property
    def control(self) -> str:
        return self.members[0].control

    @property
    def residual_scale(self) -> tuple[float, ...] | None:
        return self.members[0].residual_scale

    @property
    def timing(self) -> str:
        return self.members[0].timing

    @classmethod
    def load(cls, path: str | Path) -> EnsemblePolicy:
        """Load the members listed in ``path/ensemble.json`` (subdirectories of `path`)."""
        p = Path(path)
        spec = json.loads((p / ENSEMBLE_FILE).read_text())
        return cls(p, [LearnedPolicy.load(p / m) for m in spec["members"]])

    def act(self, obs: np.ndarray) -> np.ndarray:
        # (The float32 member actions summed in float64 in member order: the same
        # bits for any batch.)
        return np.mean([m.act(obs) for m in self.members], axis=0, dtype=np.float64).astype(np.float32)


Policy = LearnedPolicy | EnsemblePolicy
"""A learned policy: one network or an ensemble."""


def load_policy(path: str | Path) -> Policy:
    """An :class:`EnsemblePolicy` if `path` holds ``ensemble.json``, else a :class:`LearnedPolicy`."""
    p = Path(path)
    return EnsemblePolicy.load(p) if (p / ENSEMBLE_FILE).exists() else LearnedPolicy.load(p)


@dataclass
class EpisodeMetrics:
    """Per-episode metrics of one scenario set (arrays over episodes)."""

    rms_error: np.ndarray  # (N, 4) x, y, z, phi
    max_error: np.ndarray  # (N, 4)
    rms_position: np.ndarray  # (N,)
    crashed: np.ndarray  # (N,) bool (any early termination)
    crash_time_s: np.ndarray  # (N,) NaN if not crashed
    effort: np.ndarray  # (N,) mean |input − trim| over the episode
    saturation_fraction: np.ndarray  # (N,)
    duration_s: np.ndarray  # (N,)
    histories: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "rms_error": self.rms_error.tolist(),
            "max_error": self.max_error.tolist(),
            "rms_position": self.rms_position.tolist(),
            "crashed": self.crashed.tolist(),
            "crash_time_s": [None if np.isnan(t) else float(t) for t in self.crash_time_s],
            "effort": self.effort.tolist(),
            "saturation_fraction": self.saturation_fraction.tolist(),
            "duration_s": self.duration_s.tolist(),
        }


TRIM = np.array([0.0, 0.0, 0.5, 0.5, 0.5, 0.5])


def run_scenarios(
    policy: str | Policy,
    task: str,
    seed: int,
    num_episodes: int,
    randomize: Randomization | str | None = "default",
    record: tuple[int, ...] = (),
    progress: bool = False,
    **env_kwargs: Any,
) -> EpisodeMetrics:
    """Fly `num_episodes` episodes (seeds ``seed .. seed + n − 1``) with `policy`, all
    in one vector env; each env is stopped at the end of its first episode."""
    control = "residual" if policy == "lqi" else policy.control  # type: ignore[union-attr]
    if not isinstance(policy, str) and policy.residual_scale is not None and control == "residual":
        env_kwargs.setdefault("residual_scale", policy.residual_scale)
    if not isinstance(policy, str):
        env_kwargs.setdefault("timing", policy.timing)
    venv = FlapMAVVectorEnv(num_episodes, task=task, control=control, randomize=randomize, **env_kwargs)
    obs, info = venv.reset(seed=seed)
    n = num_episodes
    active = np.ones(n, dtype=bool)
    sq = np.zeros((n, 4))
    mx = np.zeros((n, 4))
    effort = np.zeros(n)
    sat = np.zeros(n)
    count = np.zeros(n)
    crashed = np.zeros(n, dtype=bool)
    crash_t = np.full(n, np.nan)
    dur = np.zeros(n)
    hist: dict[int, dict[str, list[Any]]] = {
        i: {"time_s": [], "state": [], "reference": [], "inputs": []} for i in record
    }
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=n, desc=f"{task} {policy if isinstance(policy, str) else policy.path.name}", leave=False
        )
    zero = np.zeros((n, 6), np.float32)
    while active.any():
        action = zero if policy == "lqi" else policy.act(obs)  # type: ignore[union-attr]
        obs, _, term, trunc, info = venv.step(action)
        e = info["state"][:, :4] - info["reference"]
        a = active
        sq[a] += e[a] ** 2
        mx[a] = np.maximum(mx[a], np.abs(e[a]))
        effort[a] += np.abs(info["inputs"][a] - TRIM).mean(axis=1)
        sat[a] += info["saturated"][a]
        count[a] += 1
        for i in record:
            if active[i]:
                h = hist[i]
                h["time_s"].append(float(info["time_s"][i]))
                h["state"].append(info["state"][i].copy())
                h["reference"].append(info["reference"][i].copy())
                h["inputs"].append(info["inputs"][i].copy())
        done = (term | trunc) & active
        for i in np.flatnonzero(done):
            dur[i] = info["time_s"][i]
            if term[i]:
                crashed[i] = True
                crash_t[i] = info["time_s"][i]
        if bar is not None and done.any():
            bar.update(int(done.sum()))
        active &= ~done
    if bar is not None:
        bar.close()
    c = np.maximum(count, 1)[:, None]
    rms = np.sqrt(sq / c)
    return EpisodeMetrics(
        rms_error=rms,
        max_error=mx,
        rms_position=np.sqrt((sq[:, :3] / c).sum(axis=1)),
        crashed=crashed,
        crash_time_s=crash_t,
        effort=effort / c[:, 0],
        saturation_fraction=sat / c[:, 0],
        duration_s=dur,
        histories={i: {k: np.asarray(v) for k, v in h.items()} for i, h in hist.items()},
    )


def bootstrap_ci(x: np.ndarray, seed: int = 0, reps: int = 2000, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean (seeded, so reports regenerate exactly)."""
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (reps, len(x)))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, 1 - (1 - level) / 2])
    return float(lo), float(hi)
