"""stable-baselines3 training of residual (or direct) policies under randomised
parametric uncertainty, on the native SB3 VecEnv (all envs in one Rust call).

Each run directory holds ``config.json`` (the typed config), ``model.zip`` (last),
``best/`` (best on the validation draws: ``model.zip``, ``obs_norm.npz``,
``config.json``), ``checkpoints/``, ``eval.csv`` (validation curve), TensorBoard logs
in ``tb/`` and ``obs_norm.npz``; with ``ensemble_steps``, ``ensemble/`` (the mean action
of those checkpoints, with its validation in ``validation.json``). ``resume`` continues
from a checkpoint.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from flapmav_env.errors import InvalidConfigError
from flapmav_env.randomization import resolve

OBS_SIZE = 35
"""Length of the envs' observation vector (``obs_mask`` indexes it)."""
MAX_ENVS = 1_000_000
"""The native env's largest batch (``EnvCore``'s ``num_envs`` range)."""

# Options a resumed run cannot change: the checkpoint keeps its own algorithm,
# network and hyperparameters, and the run's validation curve its own draws.
_FIXED_ON_RESUME = tuple(
    "algo task control randomize num_envs seed learning_rate lr_schedule n_steps batch_size "
    "n_epochs gamma gae_lambda clip_range ent_coef log_std_init net_arch normalize_obs "
    "normalize_reward eval_episodes eval_seed eval_duration_s mission_eval_episodes "
    "mission_eval_duration_s extra_eval_sets selection mission_envs residual_scale obs_mask "
    "reward extra timing".split()
)


@dataclass(frozen=True)
class TrainConfig:
    """Typed training configuration (saved as ``config.json`` next to each run)."""

    algo: str = "ppo"
    """"ppo" or "sac"."""
    task: str = "track"
    control: str = "residual"
    randomize: str = "default"
    num_envs: int = 64
    total_timesteps: int = 2_000_000
    """The run's total environment steps (a resumed run trains the rest, or what
    ``train``'s ``add_timesteps`` asks for, and records its new total here)."""
    seed: int = 1
    learning_rate: float = 3e-4
    lr_schedule: str = "constant"
    """"constant" or "linear" (decays to 0 over the run, the usual PPO schedule)."""
    n_steps: int = 256
    batch_size: int = 4096
    n_epochs: int = 5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.0
    net_arch: tuple[int, ...] = (64, 64)
    normalize_obs: bool = True
    normalize_reward: bool = True
    eval_every_steps: int = 200_000
    eval_episodes: int = 32
    eval_seed: int = 900_000
    """Validation draws: seeds eval_seed .. eval_seed + eval_episodes − 1 (never the report's)."""
    eval_duration_s: float = 10.0
    mission_eval_episodes: int = 0
    """If > 0, every validation also flies this many randomised Mission-task draws (same
    seeds), and their crash rate joins the score that picks the best checkpoint: a policy
    trained on one task is then also ranked on how it flies the waypoint mission."""
    mission_eval_duration_s: float = 60.0
    extra_eval_sets: tuple[tuple[int, int], ...] = ()
    """More validation sets of the training task, (first seed, draws) each, flown at every
    evaluation (e.g. ((700000, 256),)); used by ``selection = "no_new_crashes"``."""
    selection: str = "score"
    """How the kept checkpoint ("best/") is chosen among the evaluations: "score" (lowest
    hover RMS + hover crash rate + mission crash rate, on the main validation set) or
    "no_new_crashes" (among the evaluations that crash no validation draw the LQI flies, on
    every validation set including the missions: the lowest hover RMS averaged over the
    hover sets, each set's mean counting once; the untrained residual, which is the LQI,
    always qualifies). On resume the kept model is replaced only by a better one."""
    mission_envs: int = 0
    """How many of the ``num_envs`` training envs fly the randomised Mission task instead of
    ``task`` (0: none), so that the policy also meets the waypoint legs' reference speeds."""
    residual_scale: tuple[float, ...] = (0.5, 2.0, 0.5, 2.0, 0.005, 0.005)
    timing: str = "right_wing"
    """When the env's LQI base updates (``flapmav_env`` ``timing=``): ``"right_wing"`` (the
    shipped policies') or ``"per_wing"``; the validation's LQI flies the same timing."""
    obs_mask: tuple[int, ...] = ()
    """Observation components the policy does not see (set to 0), e.g. the absolute heading
    and body velocities (indices 20, 23, 24, 25) and the reference derivatives (16-19)."""
    reward: dict[str, float] = field(default_factory=dict)
    """Overrides of the env's reward weights (``flapmav_env`` ``reward=``), e.g. {"effort_weight": 0.2}."""
    checkpoint_every_steps: int = 500_000
    ensemble_steps: tuple[int, ...] = ()
    """If set, the run also writes ``ensemble/``: the mean action of the checkpoints saved at
    these step counts (each the first checkpoint at or after it), flown on the same
    validation sets. A checkpoint ensemble spans training stages whose rare failures differ."""
    torch_threads: int = 1
    extra: dict[str, Any] = field(default_factory=dict)
    """More keyword arguments for the SB3 algorithm's constructor (e.g. {"use_sde": true})."""

    def __post_init__(self) -> None:
        if self.lr_schedule not in ("constant", "linear"):
            raise InvalidConfigError(
                f"`lr_schedule` must be 'constant' or 'linear', got {self.lr_schedule!r}"
            )
        if self.algo not in ("ppo", "sac"):
            raise InvalidConfigError(f"`algo` must be 'ppo' or 'sac', got {self.algo!r}")
        if self.control not in ("residual", "direct"):
            raise InvalidConfigError(f"`control` must be 'residual' or 'direct', got {self.control!r}")
        if self.task not in ("hover", "track", "mission"):
            raise InvalidConfigError(f"`task` must be hover, track or mission, got {self.task!r}")
        if self.mission_eval_episodes < 0:
            raise InvalidConfigError(
                f"`mission_eval_episodes` must be >= 0, got {self.mission_eval_episodes}"
            )
        if not self.mission_eval_duration_s > 0:
            raise InvalidConfigError(
                f"`mission_eval_duration_s` must be > 0 s, got {self.mission_eval_duration_s}"
            )
        if self.timing not in ("right_wing", "per_wing"):
            raise InvalidConfigError(f"`timing` must be 'right_wing' or 'per_wing', got {self.timing!r}")
        if self.selection not in ("score", "no_new_crashes"):
            raise InvalidConfigError(
                f"`selection` must be 'score' or 'no_new_crashes', got {self.selection!r}"
            )

        def positive_int(v: Any) -> bool:
            return isinstance(v, int) and not isinstance(v, bool) and v > 0

        for name in ("num_envs", "total_timesteps", "n_steps", "batch_size", "n_epochs", "eval_episodes"):
            v = getattr(self, name)
            if not positive_int(v):
                raise InvalidConfigError(f"`{name}` must be a positive integer, got {v!r}")
        # Checked here, before a run directory exists (the env would refuse them later,
        # under its own name `num_envs`): every size that becomes one env batch.
        for name in ("num_envs", "eval_episodes", "mission_eval_episodes"):
            v = getattr(self, name)
            if isinstance(v, int) and v > MAX_ENVS:
                raise InvalidConfigError(f"`{name}` must be at most {MAX_ENVS} (one env batch), got {v}")
        if not isinstance(self.randomize, str):
            raise InvalidConfigError(f"`randomize` must be a preset name, got {self.randomize!r}")
        resolve(self.randomize)
        for name in ("seed", "eval_seed"):
            # Required: a None seed would let SB3 and torch draw from global entropy.
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**32):
                raise InvalidConfigError(f"`{name}` must be an integer in [0, 2**32 - 1], got {v!r}")
        if not isinstance(self.extra_eval_sets, tuple | list):
            raise InvalidConfigError(
                f"`extra_eval_sets` must be a list of [seed, draws] pairs, got {self.extra_eval_sets!r}"
            )
        for s in self.extra_eval_sets:
            if not (isinstance(s, tuple | list) and len(s) == 2 and all(positive_int(v) for v in s)):
                raise InvalidConfigError(
                    f"`extra_eval_sets` must be a list of [seed, draws] pairs of positive integers, got {s!r}"
                )
            if s[1] > MAX_ENVS:
                raise InvalidConfigError(
                    f"`extra_eval_sets` draws must be at most {MAX_ENVS} (one env batch), got {s!r}"
                )
        steps = self.ensemble_steps
        if not isinstance(steps, tuple | list) or not all(positive_int(v) for v in steps):
            raise InvalidConfigError(f"`ensemble_steps` must be a list of positive integers, got {steps!r}")
        for v in steps:
            if v > self.total_timesteps:
                raise InvalidConfigError(
                    f"`ensemble_steps` must lie in (0, total_timesteps = {self.total_timesteps}], got {v} "
                    "(a shorter run, e.g. a smoke test of a shipped config, needs its own ensemble "
                    "steps or none: `--ensemble-steps none`)"
                )
            if v % self.checkpoint_every_steps:
                raise InvalidConfigError(
                    f"`ensemble_steps` must be multiples of checkpoint_every_steps = "
                    f"{self.checkpoint_every_steps}, got {v}"
                )
        if len(set(steps)) != len(steps):
            raise InvalidConfigError(f"`ensemble_steps` must not repeat a step, got {steps!r}")
        for name in ("eval_every_steps", "checkpoint_every_steps", "torch_threads"):
            v = getattr(self, name)
            if not positive_int(v):
                raise InvalidConfigError(f"`{name}` must be a positive integer, got {v!r}")

        def real(v: Any) -> bool:
            return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

        ranges = {
            "learning_rate": (lambda v: v > 0, "a finite number > 0"),
            "gamma": (lambda v: 0 < v <= 1, "in (0, 1]"),
            "gae_lambda": (lambda v: 0 <= v <= 1, "in [0, 1]"),
            "clip_range": (lambda v: v > 0, "a finite number > 0"),
            "ent_coef": (lambda v: v >= 0, "a finite number >= 0"),
            "log_std_init": (lambda v: -20 <= v <= 5, "in [-20, 5]"),
            "eval_duration_s": (lambda v: v > 0, "a finite number of seconds > 0"),
        }
        for name, (ok, allowed) in ranges.items():
            v = getattr(self, name)
            if not (real(v) and ok(v)):
                raise InvalidConfigError(f"`{name}` must be {allowed}, got {v!r}")
        arch = self.net_arch
        if not (isinstance(arch, tuple) and arch and all(positive_int(v) for v in arch)):
            raise InvalidConfigError(
                f"`net_arch` must be a non-empty list of positive layer widths, got {arch!r}"
            )
        scale = self.residual_scale
        if not (isinstance(scale, tuple) and len(scale) == 6 and all(real(v) and v > 0 for v in scale)):
            raise InvalidConfigError(
                f"`residual_scale` must be 6 finite numbers > 0 (one per input), got {scale!r}"
            )
        mask = self.obs_mask
        if not (
            isinstance(mask, tuple)
            and all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < OBS_SIZE for i in mask)
            and len(set(mask)) == len(mask)
        ):
            raise InvalidConfigError(
                f"`obs_mask` must be distinct observation indices in [0, {OBS_SIZE - 1}], got {mask!r}"
            )
        for name in ("reward", "extra"):
            v = getattr(self, name)
            if not (isinstance(v, dict) and all(isinstance(k, str) for k in v)):
                raise InvalidConfigError(f"`{name}` must be an object of named options, got {v!r}")
        for key, w in self.reward.items():
            # (Names and ranges are the env's to check; train() builds it before the run directory.)
            if not real(w):
                raise InvalidConfigError(f"`reward[{key!r}]` must be a finite number, got {w!r}")
        m = self.mission_envs
        if not (isinstance(m, int) and not isinstance(m, bool) and 0 <= m < self.num_envs):
            raise InvalidConfigError(
                f"`mission_envs` must be an integer in [0, num_envs - 1 = {self.num_envs - 1}], got {m!r}"
            )

    def check_rollout(self) -> None:
        """A fresh PPO run's mini-batch must fit in one rollout. (Not checked on resume: a
        run made before the check keeps its fixed sizes.)"""
        rollout = self.n_steps * self.num_envs
        if self.algo == "ppo" and self.batch_size > rollout:
            # (SB3 would only warn, and train on each whole rollout as one truncated batch.)
            raise InvalidConfigError(
                f"`batch_size` = {self.batch_size} exceeds one PPO rollout, n_steps × num_envs = "
                f"{self.n_steps} × {self.num_envs} = {rollout}: set batch_size to at most {rollout}, "
                "ideally a divisor of it (`--batch-size`), or raise n_steps or num_envs"
            )

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise InvalidConfigError(f"unknown training options: {sorted(unknown)}")
        d = dict(d)
        for key in ("net_arch", "residual_scale", "obs_mask", "ensemble_steps"):
            if key in d:
                if not isinstance(d[key], list | tuple):
                    raise InvalidConfigError(f"`{key}` must be a list, got {d[key]!r}")
                d[key] = tuple(d[key])
        sets = d.get("extra_eval_sets")
        if isinstance(sets, list | tuple):
            d["extra_eval_sets"] = tuple(tuple(s) if isinstance(s, list | tuple) else s for s in sets)
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["net_arch"] = list(self.net_arch)
        d["residual_scale"] = list(self.residual_scale)
        d["obs_mask"] = list(self.obs_mask)
        d["ensemble_steps"] = list(self.ensemble_steps)
        d["extra_eval_sets"] = [list(s) for s in self.extra_eval_sets]
        return d


def _learning_rate(cfg: TrainConfig) -> Any:
    """SB3 learning rate: a float, or a schedule of the remaining progress (1 → 0)."""
    if cfg.lr_schedule == "linear":
        lr0 = cfg.learning_rate
        return lambda progress_remaining: lr0 * progress_remaining
    return cfg.learning_rate


def _mask_class() -> Any:
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class MaskObservation(VecEnvWrapper):  # type: ignore[misc]
        """Zero the observation components `indices` (the policy never sees them)."""

        def __init__(self, venv: Any, indices: tuple[int, ...]) -> None:
            super().__init__(venv)
            self.indices = list(indices)

        def _mask(self, obs: np.ndarray) -> np.ndarray:
            obs = obs.copy()
            obs[..., self.indices] = 0.0
            return obs

        def reset(self) -> np.ndarray:
            return self._mask(self.venv.reset())

        def step_wait(self) -> Any:
            obs, rew, done, infos = self.venv.step_wait()
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = self._mask(info["terminal_observation"])
            return self._mask(obs), rew, done, infos

    return MaskObservation


def mask_observation(venv: Any, indices: tuple[int, ...]) -> Any:
    """An SB3 VecEnv wrapper that zeroes observation components `indices`."""
    return _mask_class()(venv, indices)


def _obs_stats(vec: Any) -> tuple[np.ndarray, np.ndarray, float]:
    return vec.obs_rms.mean.copy(), vec.obs_rms.var.copy(), float(vec.clip_obs)


def _save_norm(path: Path, vec: Any, stats: tuple[np.ndarray, np.ndarray, float] | None = None) -> None:
    """The observation statistics of `vec` (or the given `stats`) for evaluation."""
    if stats is None and hasattr(vec, "obs_rms"):
        stats = _obs_stats(vec)
    if stats is not None:
        mean, var, clip = stats
        np.savez(path, mean=mean, var=var, clip_obs=clip)


def eval_columns(cfg: TrainConfig) -> list[str]:
    """The columns of a run's ``eval.csv`` (one row per validation)."""
    cols = [
        "timesteps",
        "wall_s",
        "mean_rms_position_m",
        "crash_rate",
        "lqi_mean_rms_position_m",
        "lqi_crash_rate",
    ]
    if cfg.mission_eval_episodes:
        cols += ["mission_crash_rate", "lqi_mission_crash_rate"]
    for seed, _ in cfg.extra_eval_sets:
        cols += [f"rms_{seed}_m", f"crash_rate_{seed}"]
    if cfg.selection == "no_new_crashes":
        cols += ["new_crashes", "mean_rms_all_sets_m", "eligible"]
    return cols


def new_crashes(pairs: list[tuple[np.ndarray, np.ndarray]]) -> int:
    """Validation draws the policy loses although the LQI flies them, summed over
    (policy crashed, LQI crashed) pairs of boolean arrays (one pair per validation set)."""
    return sum(int((mine & ~lqi).sum()) for mine, lqi in pairs)


def selection_score(cfg: TrainConfig, row: dict[str, float]) -> float:
    """The score of one validation (an ``eval.csv`` row by column name) under
    ``cfg.selection``; the kept model has the lowest, ``inf`` never qualifies.

    "score": hover RMS + hover crash rate (+ mission crash rate), a crash costing as much
    as a metre of RMS error. "no_new_crashes": the RMS averaged over the hover sets if the
    policy lost no validation draw the LQI flies (so it crashed no more missions than the
    LQI either), else ``inf``."""
    if cfg.selection == "no_new_crashes":
        return row["mean_rms_all_sets_m"] if row["eligible"] else float("inf")
    score = row["mean_rms_position_m"] + row["crash_rate"]
    if "mission_crash_rate" in row:
        score += row["mission_crash_rate"]
    return score


def ensemble_members(wanted: tuple[int, ...], saved: list[int], within: int) -> list[int]:
    """For each wanted step count, the first saved checkpoint step at or after it (and
    less than `within` steps later: a checkpoint is saved at the first rollout past
    every multiple of ``checkpoint_every_steps``)."""
    out = []
    for w in wanted:
        later = [s for s in sorted(saved) if w <= s < w + within]
        if not later:
            raise InvalidConfigError(
                f"no checkpoint in [{w}, {w + within}) for ensemble_steps (saved: {sorted(saved)})"
            )
        if later[0] in out:
            raise InvalidConfigError(
                f"ensemble steps {wanted} map to checkpoint {later[0]} twice (saved: {sorted(saved)})"
            )
        out.append(later[0])
    return out


def build_ensemble(run_dir: str | Path, cfg: TrainConfig) -> Path:
    """Write the ensemble of `run_dir`'s checkpoints at ``cfg.ensemble_steps`` to
    ``run_dir/ensemble``: one member directory per checkpoint (model, its observation
    statistics, the run's config), ``ensemble.json``, and the run's ``config.json`` and
    ``eval.csv``."""
    import pickle

    from baselines.evaluate import ENSEMBLE_FILE

    run = Path(run_dir)
    out = run / "ensemble"
    ckpts = run / "checkpoints"
    saved = [int(z.stem.removeprefix("step_")) for z in ckpts.glob("step_*.zip")]
    members = ensemble_members(cfg.ensemble_steps, saved, cfg.checkpoint_every_steps)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    names = []
    for step in members:
        name = f"step_{step}"
        (out / name).mkdir()
        shutil.copy(ckpts / f"{name}.zip", out / name / "model.zip")
        shutil.copy(run / "config.json", out / name / "config.json")
        norm = ckpts / f"{name}_vecnormalize.pkl"
        if norm.exists():
            with norm.open("rb") as f:
                _save_norm(out / name / "obs_norm.npz", pickle.load(f))
        elif cfg.normalize_obs:
            # Without its statistics the member would act on unnormalised observations.
            raise InvalidConfigError(f"checkpoint {name} of {run} has no {norm.name}")
        names.append(name)
    (out / ENSEMBLE_FILE).write_text(json.dumps({"members": names}, indent=2))
    for f in ("config.json", "eval.csv"):
        if (run / f).exists():
            shutil.copy(run / f, out / f)
    return out


def _norm_beside(resume: Path) -> Path:
    """The VecNormalize statistics saved with checkpoint `resume`: a checkpoint's beside
    it, a run's final ones as ``vecnormalize.pkl``."""
    for norm in (resume.with_name(resume.stem + "_vecnormalize.pkl"), resume.with_name("vecnormalize.pkl")):
        if norm.exists():
            return norm
    raise InvalidConfigError(
        f"--resume {str(resume)!r}: no VecNormalize statistics beside it ({resume.stem}_vecnormalize.pkl "
        "or vecnormalize.pkl), so training would restart them; resume from a run's checkpoints/ "
        "or its final model.zip (best/ and ensemble/ hold only the frozen statistics for evaluation)"
    )


def run_config_path(out: Path, resume: Path) -> Path | None:
    """The `config.json` of the run a resumed training continues: `out`'s, else the
    checkpoint's own directory's (a run's `model.zip`, `best/`, an ensemble member), else
    its parent's when the checkpoint sits in a run's `checkpoints/`. None if none exists.
    (Not simply the checkpoint's grandparent: for `RUN/model.zip` that is the directory
    holding the run, where another run's config may lie.)"""
    candidates = [out / "config.json", resume.parent / "config.json"]
    if resume.parent.name == "checkpoints":
        candidates.append(resume.parent.parent / "config.json")
    return next((c for c in candidates if c.is_file()), None)


def _check_run_dir(cfg: TrainConfig, out: Path, resume: Path | None) -> None:
    """Refuse to mix runs: a fresh run needs an `out` without a run in it; a resumed run
    must keep the options its checkpoint and validation curve were made with."""
    if resume is None:
        held = [n for n in ("config.json", "eval.csv", "model.zip") if (out / n).exists()]
        if held:
            raise InvalidConfigError(
                f"--out {str(out)!r} already holds a training run ({', '.join(held)}): choose a new "
                "directory, or continue that run with --resume <checkpoint>"
            )
        return
    if not resume.is_file() and resume.with_suffix(".zip").is_file():
        resume = resume.with_suffix(".zip")
    if cfg.normalize_obs or cfg.normalize_reward:
        _norm_beside(resume)
    run_cfg = run_config_path(out, resume)
    if run_cfg is None:
        return
    try:
        before = json.loads(run_cfg.read_text())
    except (OSError, json.JSONDecodeError):
        return
    now = cfg.to_dict()
    # Keys an older run's config lacks had their defaults then (e.g. timing).
    defaults = TrainConfig().to_dict()
    changed = [k for k in _FIXED_ON_RESUME if before.get(k, defaults[k]) != now[k]]
    if changed:
        diffs = ", ".join(f"{k}: {before.get(k, defaults[k])!r} -> {now[k]!r}" for k in changed)
        raise InvalidConfigError(
            f"--resume: the run's {run_cfg} fixes {diffs}; a resumed run keeps its checkpoint's "
            "options and validation (only total_timesteps and the checkpoint/evaluation cadence "
            "may change); pass the run's config with --config"
        )


# Constructor arguments the script sets itself, per algorithm (`extra` may not repeat them).
_SET_BY_SCRIPT = {
    "PPO": frozenset(
        "policy env learning_rate n_steps batch_size n_epochs gamma gae_lambda clip_range ent_coef "
        "policy_kwargs tensorboard_log seed device verbose".split()
    ),
    "SAC": frozenset(
        "policy env learning_rate batch_size gamma train_freq gradient_steps learning_starts "
        "policy_kwargs tensorboard_log seed device verbose".split()
    ),
}


def _check_extra(cfg: TrainConfig, algo: Any) -> None:
    """`extra` names only constructor arguments of the algorithm that the script leaves free,
    checked before the run directory exists (SB3 itself would fail after it does)."""
    import inspect

    taken = _SET_BY_SCRIPT[algo.__name__] | {"self", "_init_setup_model"}
    free = sorted(set(inspect.signature(algo.__init__).parameters) - taken)
    for key in cfg.extra:
        if key not in free:
            raise InvalidConfigError(
                f"`extra` key {key!r} is not a free {algo.__name__} argument; allowed: {', '.join(free)}"
            )


def make_run_dir(out: Path) -> None:
    """Create the run directory `out`, or say clearly why it cannot be."""
    from flapmav_env.cli import writable_dir

    writable_dir(out)


def resume_seed(seed: int, step: int) -> int:
    """The envs' seed of a run resumed at `step`: drawn from (seed, step) into
    [2³¹, 2³¹ + 2³⁰), above every fixed seed range the project evaluates on (validation
    700000.. and 900000.., the report's 30000000.. and 40000000.., the documented
    experiments' 5000000.. to 8000000..). Until session 28 it was seed + step, which for
    resumes at 5M-8M steps landed on those sets."""
    return 2**31 + int(np.random.SeedSequence([seed, step]).generate_state(1)[0]) % 2**30


def train(
    cfg: TrainConfig,
    out_dir: str | Path,
    resume: str | Path | None = None,
    progress: bool = True,
    add_timesteps: int | None = None,
    announce: Callable[[], None] | None = None,
) -> Path:
    """Train per `cfg` into `out_dir`; returns the run directory.

    With `resume` (a checkpoint), training continues from the checkpoint's step count up
    to ``cfg.total_timesteps`` (e.g. after an interruption), or for `add_timesteps` more
    steps; ``config.json`` then records the run's new total. `announce` is called once
    everything that can refuse the config has accepted it (the CLI prints what it runs).
    """
    if add_timesteps is not None and (
        resume is None or not (isinstance(add_timesteps, int) and add_timesteps > 0)
    ):
        raise InvalidConfigError(
            f"`add_timesteps` must be a positive integer, and only with `resume`; got {add_timesteps!r}"
        )
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from baselines.evaluate import LearnedPolicy, Policy, load_policy, run_scenarios
    from flapmav_env.sb3 import ConcatVecEnv, FlapMAVVecEnv

    out = Path(out_dir)
    if resume is None:
        cfg.check_rollout()
    _check_run_dir(cfg, out, None if resume is None else Path(resume))
    _check_extra(cfg, PPO if cfg.algo == "ppo" else SAC)
    torch.set_num_threads(cfg.torch_threads)
    # The run directory is made only once everything that can refuse the config has
    # (the envs check the reward weights, SB3 the `extra` values): a refused config
    # leaves no directory behind.
    env_kwargs = {
        "control": cfg.control,
        "randomize": cfg.randomize,
        "residual_scale": cfg.residual_scale,
        "reward": cfg.reward or None,
        "timing": cfg.timing,
    }
    # SB3 and VecMonitor read only the adapter's own info keys: the others are not built.
    lean = {"info_keys": ()}
    env: Any = FlapMAVVecEnv(cfg.num_envs - cfg.mission_envs, task=cfg.task, **lean, **env_kwargs)
    if cfg.mission_envs:
        env = ConcatVecEnv([env, FlapMAVVecEnv(cfg.mission_envs, task="mission", **lean, **env_kwargs)])
    env.seed(cfg.seed)
    venv: Any = VecMonitor(env)
    if cfg.obs_mask:
        venv = mask_observation(venv, cfg.obs_mask)
    if cfg.normalize_obs or cfg.normalize_reward:
        venv = VecNormalize(
            venv, norm_obs=cfg.normalize_obs, norm_reward=cfg.normalize_reward, gamma=cfg.gamma
        )
    policy_kwargs = {"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init}
    if resume is not None:
        algo_cls = PPO if cfg.algo == "ppo" else SAC
        try:
            model = algo_cls.load(resume, env=venv, device="cpu")
        except (KeyError, AttributeError, ValueError) as e:
            raise InvalidConfigError(
                f"--resume {str(resume)!r} is not a {cfg.algo.upper()} checkpoint of this config ({e})"
            ) from None
        model.tensorboard_log = str(out / "tb")  # (the checkpoint keeps its old run's path)
        if isinstance(venv, VecNormalize):
            venv = VecNormalize.load(str(_norm_beside(Path(resume))), venv.venv)
            model.set_env(venv)
    elif cfg.algo == "ppo":
        model = PPO(
            "MlpPolicy",
            venv,
            learning_rate=_learning_rate(cfg),
            n_steps=cfg.n_steps,
            batch_size=cfg.batch_size,
            n_epochs=cfg.n_epochs,
            gamma=cfg.gamma,
            gae_lambda=cfg.gae_lambda,
            clip_range=cfg.clip_range,
            ent_coef=cfg.ent_coef,
            policy_kwargs=policy_kwargs,
            tensorboard_log=str(out / "tb"),
            seed=cfg.seed,
            device="cpu",
            verbose=0,
            **cfg.extra,
        )
    else:
        model = SAC(
            "MlpPolicy",
            venv,
            learning_rate=_learning_rate(cfg),
            batch_size=min(cfg.batch_size, 1024),
            gamma=cfg.gamma,
            train_freq=1,
            gradient_steps=max(1, cfg.num_envs // 16),
            learning_starts=min(10_000, cfg.total_timesteps // 4),
            policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init},
            tensorboard_log=str(out / "tb"),
            seed=cfg.seed,
            device="cpu",
            verbose=0,
            **cfg.extra,
        )
    if resume is None and cfg.control == "residual":
        # Start from exactly the thesis controller: a zero action head gives a zero
        # residual for every observation (the default small random init does not,
        # and a constant bias of a few 1e-3 on uRW − uLW alone drifts the heading).
        head = model.policy.action_net if cfg.algo == "ppo" else model.policy.actor.mu
        # (SAC with gSDE wraps its mean head in a Sequential: zero its last Linear.)
        linears = [m for m in head.modules() if isinstance(m, torch.nn.Linear)]
        torch.nn.init.zeros_(linears[-1].weight)
        torch.nn.init.zeros_(linears[-1].bias)
    start = model.num_timesteps
    if resume is not None:
        # New episodes, not a replay of the first run's (still deterministic for a given
        # checkpoint), and none of the validation or report draws.
        env.seed(resume_seed(cfg.seed, start))
    steps = cfg.total_timesteps - start if add_timesteps is None else add_timesteps
    if steps <= 0:
        raise InvalidConfigError(
            f"--resume: the checkpoint is at {start:,} steps and the run is configured for "
            f"{cfg.total_timesteps:,} in total; pass --total-timesteps N to train N more"
        )
    end = start + steps
    cfg = replace(cfg, total_timesteps=end)
    # The ensemble's checkpoints must be among the ones this run will save: refuse now
    # rather than after the training.
    if cfg.ensemble_steps and not all(start < s <= end for s in cfg.ensemble_steps):
        raise InvalidConfigError(
            f"`ensemble_steps` {list(cfg.ensemble_steps)} must lie in ({start}, {end}], the steps "
            "this run saves checkpoints in (a resumed run saves only its own)"
        )
    eval_csv = out / "eval.csv"
    checked = cfg.selection == "no_new_crashes"
    columns = eval_columns(cfg)
    best_so_far = np.inf
    if eval_csv.exists():
        # Resuming into a run: same validation, and the kept model stays unless beaten
        # (checked before config.json is rewritten).
        lines = eval_csv.read_text().splitlines()
        if lines[0].split(",") != columns:
            raise InvalidConfigError(
                f"cannot resume into {out}: its eval.csv has columns {lines[0]!r}, this config's "
                f"validation writes {','.join(columns)!r} (same extra_eval_sets, selection and "
                "mission_eval_episodes needed)"
            )
        for line in lines[1:]:
            values = dict(zip(columns, map(float, line.split(",")), strict=True))
            best_so_far = min(best_so_far, selection_score(cfg, values))
    # (Made and written only now: a config refused above must not leave a "run" in `out`.)
    make_run_dir(out)
    if announce is not None:
        announce()
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    # SB3 resets the envs when learning starts, and a VecNormalize in training mode
    # folds that reset into its statistics: the resumed run's first validation uses
    # the checkpoint's statistics as saved, so it repeats the checkpoint's own row.
    resume_stats = _obs_stats(venv) if resume is not None and hasattr(venv, "obs_rms") else None
    ckpt_dir = out / "checkpoints"
    ckpt_dir.mkdir(exist_ok=True)
    if not eval_csv.exists():
        eval_csv.write_text(",".join(columns) + "\n")
    hover_sets = [(cfg.eval_seed, cfg.eval_episodes), *cfg.extra_eval_sets]

    def hover(policy: str | Policy, seed: int, n: int) -> Any:
        return run_scenarios(
            policy, cfg.task, seed, n, cfg.randomize, duration_s=cfg.eval_duration_s, timing=cfg.timing
        )

    lqi_sets = [hover("lqi", seed, n) for seed, n in hover_sets]
    lqi = lqi_sets[0]
    lqi_rms, lqi_crash = float(lqi.rms_position.mean()), float(lqi.crashed.mean())

    def mission(policy: str | Policy) -> Any:
        return run_scenarios(
            policy,
            "mission",
            cfg.eval_seed,
            cfg.mission_eval_episodes,
            cfg.randomize,
            duration_s=cfg.mission_eval_duration_s,
            timing=cfg.timing,
        )

    lqi_mission = mission("lqi") if cfg.mission_eval_episodes else None
    lqi_mission_crash = float(lqi_mission.crashed.mean()) if lqi_mission is not None else float("nan")
    t0 = time.perf_counter()

    def validate(policy: Policy) -> tuple[list[Any], Any, list[tuple[np.ndarray, np.ndarray]]]:
        """Fly every validation set: the hover sets, the missions (or None), and the
        (policy crashed, LQI crashed) pairs of all of them."""
        sets = [hover(policy, seed, n) for seed, n in hover_sets]
        pairs = [(s.crashed, lq.crashed) for s, lq in zip(sets, lqi_sets, strict=True)]
        mm = mission(policy) if lqi_mission is not None else None
        if mm is not None and lqi_mission is not None:
            pairs.append((mm.crashed, lqi_mission.crashed))
        return sets, mm, pairs

    class Periodic(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.best = best_so_far
            self.next_eval = cfg.eval_every_steps
            self.next_ckpt = cfg.checkpoint_every_steps

        def _evaluate(self, stats: tuple[np.ndarray, np.ndarray, float] | None = None) -> None:
            (out / "tmp").mkdir(exist_ok=True)
            self.model.save(out / "tmp" / "model.zip")
            _save_norm(out / "tmp" / "obs_norm.npz", self.model.get_env(), stats)
            shutil.copy(out / "config.json", out / "tmp" / "config.json")
            pol = LearnedPolicy.load(out / "tmp")
            sets, mm, pairs = validate(pol)
            m = sets[0]
            rms, crash = float(m.rms_position.mean()), float(m.crashed.mean())
            row: list[Any] = [
                self.num_timesteps,
                round(time.perf_counter() - t0, 1),
                rms,
                crash,
                lqi_rms,
                lqi_crash,
            ]
            if mm is not None:
                mission_crash = float(mm.crashed.mean())
                row += [mission_crash, lqi_mission_crash]
                self.logger.record("eval/mission_crash_rate", mission_crash)
            for s in sets[1:]:
                row += [float(s.rms_position.mean()), float(s.crashed.mean())]
            if checked:
                lost = new_crashes(pairs)
                mean_rms = float(np.mean([s.rms_position.mean() for s in sets]))
                row += [lost, mean_rms, int(lost == 0)]
            score = selection_score(cfg, dict(zip(columns, map(float, row), strict=True)))
            with eval_csv.open("a", newline="") as f:
                csv.writer(f).writerow(row)
            self.logger.record("eval/mean_rms_position_m", rms)
            self.logger.record("eval/crash_rate", crash)
            if score < self.best:
                self.best = score
                if (out / "best").exists():
                    shutil.rmtree(out / "best")
                shutil.copytree(out / "tmp", out / "best")

        def _on_training_start(self) -> None:
            # The untrained residual (near-zero output) is a candidate too, so the
            # kept "best" is never worse on the validation draws than where we started.
            # On resume the counters continue from the checkpoint's step count.
            self.next_eval = self.model.num_timesteps + cfg.eval_every_steps
            self.next_ckpt = self.model.num_timesteps + cfg.checkpoint_every_steps
            if self.model.num_timesteps == 0 or resume is not None:
                self._evaluate(resume_stats)

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.next_eval += cfg.eval_every_steps
                self._evaluate()
            if self.num_timesteps >= self.next_ckpt:
                self.next_ckpt += cfg.checkpoint_every_steps
                self.model.save(ckpt_dir / f"step_{self.num_timesteps}.zip")
                if isinstance(self.model.get_env(), VecNormalize):
                    self.model.get_env().save(str(ckpt_dir / f"step_{self.num_timesteps}_vecnormalize.pkl"))
            return True

        def _on_training_end(self) -> None:
            self._evaluate()

    model.learn(
        total_timesteps=steps,  # (on resume SB3 adds these to the checkpoint's count)
        callback=Periodic(),
        progress_bar=progress,
        reset_num_timesteps=resume is None,
        tb_log_name=f"{cfg.algo}_{cfg.control}",
    )
    model.save(out / "model.zip")
    _save_norm(out / "obs_norm.npz", model.get_env())
    if isinstance(model.get_env(), VecNormalize):
        model.get_env().save(str(out / "vecnormalize.pkl"))
    shutil.rmtree(out / "tmp", ignore_errors=True)
    if cfg.ensemble_steps:
        ens_dir = build_ensemble(out, cfg)
        sets, mm, pairs = validate(load_policy(ens_dir))
        report: dict[str, Any] = {
            "hover_sets": [
                {
                    "seed": seed,
                    "draws": n,
                    "mean_rms_position_m": float(s.rms_position.mean()),
                    "crash_rate": float(s.crashed.mean()),
                    "lqi_mean_rms_position_m": float(lq.rms_position.mean()),
                    "lqi_crash_rate": float(lq.crashed.mean()),
                }
                for (seed, n), s, lq in zip(hover_sets, sets, lqi_sets, strict=True)
            ]
        }
        if mm is not None:
            report["mission_crash_rate"] = float(mm.crashed.mean())
            report["lqi_mission_crash_rate"] = lqi_mission_crash
        report["new_crashes"] = new_crashes(pairs)
        (ens_dir / "validation.json").write_text(json.dumps(report, indent=2))
    return out
