"""A stable-baselines3 ``VecEnv`` over the same batched task (no DummyVecEnv or
SubprocVecEnv around single envs): all N envs step in one Rust call.

SB3 semantics: ``step_wait`` resets finished envs in the same step and puts the
last observation in ``infos[i]["terminal_observation"]``;
``infos[i]["TimeLimit.truncated"]`` marks time-limit ends (False on every other
step, as in ``DummyVecEnv``), ``infos[i]["episode"]`` = ``{"r": return, "l": length}``
closes each episode (``VecMonitor`` adds its own with ``"t"``), and
``infos[i]["reset_info"]`` is the info of the episode that starts in its place
(what :class:`flapmav_env.LQIPolicy` needs to act on the new episode). Env ``i`` of
seed ``s`` uses seed ``s + i`` (as the Gymnasium vector env).
"""

from __future__ import annotations

import copy
import inspect
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from flapmav_env._core import VehicleParams
from flapmav_env.envs import _OBS_BOUND, INFO_KEYS, Driver, FlapMAVEnv, _check_kwargs, _spaces
from flapmav_env.errors import DTypeError, InvalidConfigError, InvalidInputError, ShapeError


def _actions(actions: np.ndarray, num_envs: int) -> np.ndarray:
    """The (num_envs, 6) float32/float64 actions, as the Gymnasium envs take them: any
    other shape is an error, not a reshape, and any other dtype an error, not a cast
    (values are checked, and clipped to the action box, by the native step)."""
    a = np.asarray(actions)
    if a.shape != (num_envs, 6):
        raise ShapeError(f"`actions` must have shape ({num_envs}, 6); got {a.shape}")
    if a.dtype not in (np.float32, np.float64):
        raise DTypeError(f"`actions` must be float32 or float64; got dtype {a.dtype}")
    # Checked here too, as the native step does, so that a ConcatVecEnv refuses them
    # before any part steps, naming the index in the whole VecEnv.
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        i, j = (int(k) for k in bad[0])
        v = "NaN" if np.isnan(a[i, j]) else f"{a[i, j]}"
        raise InvalidInputError(f"`actions`[{i}, {j}] = {v}: must be finite (in [-1, 1])")
    # (A copy: step_wait reads it later, and the caller may reuse its buffer meanwhile.)
    return a.copy()


def _info_keys(keys: Iterable[str] | None) -> frozenset[str] | None:
    """`info_keys` as a set of known keys (None: all)."""
    if keys is None:
        return None
    if isinstance(keys, str | bytes) or not isinstance(keys, Iterable):
        raise InvalidConfigError(f"`info_keys` must be None or an iterable of info keys, got {keys!r}")
    out = frozenset(keys)
    unknown = sorted(str(k) for k in out - frozenset(INFO_KEYS))
    if unknown:
        raise InvalidConfigError(f"unknown `info_keys` {unknown}; allowed: {', '.join(INFO_KEYS)}")
    return out


def _index_list(indices: VecEnvIndices, num_envs: int) -> list[int]:
    """SB3 `indices` (None, an index or a sequence of them; negative ones count from
    the end, as DummyVecEnv's list indexing) as a list in [0, num_envs)."""
    if indices is None:
        return list(range(num_envs))
    if isinstance(indices, int | np.integer):
        raw = [indices]
    elif isinstance(indices, Iterable) and not isinstance(indices, str | bytes):
        raw = list(indices)  # (SB3's VecEnvIndices: any iterable of integers)
    else:
        raise InvalidConfigError(
            f"`indices` must be None, an integer or an iterable of integers, got {type(indices).__name__}"
        )
    out = []
    for i in raw:
        if not (isinstance(i, int | np.integer) and not isinstance(i, bool) and -num_envs <= i < num_envs):
            raise InvalidConfigError(
                f"`indices` entries must be integers in [{-num_envs}, {num_envs - 1}], got {i!r}"
            )
        out.append(int(i) % num_envs)
    return out


def _check_no_options(options: list[dict[str, Any]], offset: int = 0) -> None:
    # SB3's set_options() for the next reset: FlapMAV episodes take none (see
    # FlapMAVEnv.reset), and an option silently dropped would mislead.
    for i, o in enumerate(options, start=offset):
        if o:
            raise InvalidConfigError(
                f"reset options are not used by FlapMAV envs (env {i} got keys {sorted(o)}); "
                "pass task settings as env arguments"
            )


# Per-env attributes of the adapter's envs (get_attr answers them per env, set_attr
# refuses them); every other attribute belongs to the one native driver that all
# envs share.
_ENV_ATTRS = frozenset(
    {"render_mode", "spec", "metadata", "observation_space", "action_space", "np_random_seed"}
)


def _no_pending_step() -> RuntimeError:
    return RuntimeError(
        "step_wait() has no pending actions: call step_async(actions) first, or step(actions), "
        "which does both (a step_async whose actions were refused leaves none pending)"
    )


class FlapMAVVecEnv(VecEnv):
    """SB3 VecEnv of ``num_envs`` episodes of a FlapMAV task (kwargs as the Gymnasium envs).

    `info_keys`: which of the Gymnasium envs' info keys (``flapmav_env.envs.INFO_KEYS``)
    each step's ``infos[i]`` and ``reset_infos[i]`` carry; None (the default) all of them.
    SB3's own keys (``TimeLimit.truncated`` on every step; ``terminal_observation``,
    ``episode`` and ``reset_info`` when an episode ends) are set either way, and SB3's
    algorithms and ``VecMonitor`` read no others: ``info_keys=()`` builds none of the
    rest, which for a few dozen envs cost more than the simulation step itself
    (``flapmav train`` uses it). A subset builds only its keys: for 64 envs a step took
    0.25 ms with two keys, 0.19 ms with none and 0.76 ms with all.
    """

    def __init__(
        self,
        num_envs: int,
        task: str = "hover",
        seed: int | None = None,
        info_keys: Iterable[str] | None = None,
        **kwargs: Any,
    ) -> None:
        _check_kwargs({"task": task, **kwargs})
        self._info_keys = _info_keys(info_keys)
        if kwargs.get("render_mode") is not None:
            raise InvalidConfigError(
                "the SB3 adapter does not render; use a single env with render_mode='rgb_array'"
            )
        kwargs.pop("render_mode", None)
        self.driver = Driver(num_envs, task=task, **kwargs)
        action_space, observation_space = _spaces()
        self.render_mode = None
        num_envs = self.driver.num_envs  # a plain int (a NumPy integer was accepted)
        super().__init__(num_envs, observation_space, action_space)
        # What the driver was built with (task, control, randomization, core, ...)
        # configures the native batch: set_attr may add attributes, not replace these.
        # (The constructor's option names too: most go into the native core unstored.)
        options = inspect.signature(Driver.__init__).parameters
        self._driver_fixed = (
            frozenset(vars(self.driver)) | frozenset(dir(type(self.driver))) | frozenset(options)
        )
        # Each env's own space objects, as DummyVecEnv's envs have (get_attr).
        self._env_spaces = [_spaces() for _ in range(num_envs)]
        self._actions: np.ndarray | None = None
        self._closed = False
        self._episode_returns = np.zeros(num_envs)
        self._episode_lengths = np.zeros(num_envs, dtype=np.int64)
        if seed is not None:
            self.seed(seed)

    def _infos(self, rep: dict[str, Any], start: np.ndarray) -> list[dict[str, Any]]:
        keys = self._info_keys
        return [self.driver.info(rep, i, i, bool(start[i]), keys) for i in range(self.num_envs)]

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """SB3's seeding (env i gets ``seed + i`` at the next reset), with the seed checked
        (any non-negative integer: NumPy seeds from all of its bits)."""
        bad = not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0
        if seed is not None and bad:
            raise InvalidConfigError(f"`seed` must be a non-negative integer or None, got {seed!r}")
        return super().seed(None if seed is None else int(seed))

    def reset(self) -> np.ndarray:
        self._check_open()
        _check_no_options(self._options)
        self._actions = None  # (a pending step_async is cancelled, as SB3's contract says)
        for i in range(self.num_envs):
            s = self._seeds[i] if self._seeds else None
            if s is not None or not hasattr(self, "_seeded"):
                self.driver.seed(i, s)
        self._seeded = True
        self._reset_seeds()
        self._reset_options()
        rep = self.driver.reset(list(range(self.num_envs)))
        self._episode_returns[:] = 0.0
        self._episode_lengths[:] = 0
        self.reset_infos = self._infos(rep, np.ones(self.num_envs, dtype=bool))
        return np.clip(rep["obs"], -_OBS_BOUND, _OBS_BOUND).astype(np.float32)

    def _check_open(self) -> None:
        if self._closed:
            raise gym.error.ClosedEnvironmentError("the VecEnv is closed; make a new one")

    def step_async(self, actions: np.ndarray) -> None:
        self._check_open()
        if not hasattr(self, "_seeded"):
            raise gym.error.ResetNeeded("call reset() before step()")
        self._actions = _actions(actions, self.num_envs)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise _no_pending_step()
        # Taken before stepping: rejected actions are not retried by the next call.
        actions, self._actions = self._actions, None
        rep = self.driver.step(actions)
        obs = np.clip(rep["obs"], -_OBS_BOUND, _OBS_BOUND).astype(np.float32)
        reward = rep["reward"].astype(np.float32)
        terminated = rep["terminated"]
        truncated = rep["time_up"] & ~terminated
        dones = terminated | truncated
        infos = self._infos(rep, np.zeros(self.num_envs, dtype=bool))
        for i, info in enumerate(infos):
            # (On every step, as DummyVecEnv sets it.)
            info["TimeLimit.truncated"] = bool(truncated[i])
        self._episode_returns += rep["reward"]
        self._episode_lengths += 1
        done_idx = [int(i) for i in np.flatnonzero(dones)]
        for i in done_idx:
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["episode"] = {"r": float(self._episode_returns[i]), "l": int(self._episode_lengths[i])}
        if done_idx:
            r2 = self.driver.reset(done_idx)
            obs[done_idx] = np.clip(r2["obs"], -_OBS_BOUND, _OBS_BOUND)
            for k, i in enumerate(done_idx):
                infos[i]["reset_info"] = self.driver.info(r2, k, i, True, self._info_keys)
                # (As DummyVecEnv: `reset_infos` holds each env's current episode, its own copy.)
                self.reset_infos[i] = copy.deepcopy(infos[i]["reset_info"])
            self._episode_returns[done_idx] = 0.0
            self._episode_lengths[done_idx] = 0
        return obs, reward, dones, infos

    def close(self) -> None:
        """Mark the VecEnv closed: later `reset()`/`step()` raise `ClosedEnvironmentError`."""
        self._closed = True
        self._actions = None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return _index_list(indices, self.num_envs)

    def _metadata(self) -> dict[str, Any]:
        """A fresh copy of the envs' metadata: no render modes (the adapter does not
        render) and FlapMAVEnv's frame rate, one frame per step."""
        beats = int(self.driver.wingbeats_per_step)
        fps = max(1, round(VehicleParams.nominal().omega_star_hz() / beats))
        return {**FlapMAVEnv.metadata, "render_modes": [], "render_fps": fps}

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        idx = self._indices(indices)
        if attr_name == "np_random":
            return [self.driver.rngs[i] for i in idx]
        if attr_name == "metadata":
            return [self._metadata() for _ in idx]  # each its own copy: callers may edit it
        if attr_name in ("action_space", "observation_space"):
            k = 0 if attr_name == "action_space" else 1
            return [self._env_spaces[i][k] for i in idx]
        if attr_name == "np_random_seed":
            return [self.driver.seeds[i] for i in idx]
        if attr_name in _ENV_ATTRS:  # render_mode, spec
            return [None for _ in idx]
        # The driver's methods (seed, reset, step, ...) take its own arguments, not an
        # env's: handing them out as env attributes would mislead.
        member = getattr(type(self.driver), attr_name, None)
        if callable(member) or not hasattr(self.driver, attr_name):
            hint = (
                "Gymnasium 1.x envs have none either; seed with VecEnv.seed()"
                if attr_name == "seed"
                else "they are rows of one native driver, `.driver`"
            )
            raise AttributeError(f"the envs of FlapMAVVecEnv have no attribute `{attr_name}` ({hint})")
        value = getattr(self.driver, attr_name)
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        idx = self._indices(indices)  # (once: a generator of indices is read only once)
        self._check_settable(attr_name, value, idx)
        if attr_name == "np_random":
            for i in idx:
                self.driver.rngs[i] = value  # each env's own stream, as get_attr reads it
                # (As Gymnasium's env: a generator set directly has no known seed.)
                self.driver.seeds[i] = -1
        elif idx:
            setattr(self.driver, attr_name, value)

    def _check_settable(self, attr_name: str, value: Any, indices: VecEnvIndices) -> None:
        """Raise if `set_attr(attr_name, value, indices)` would be refused."""
        idx = self._indices(indices)
        if attr_name == "np_random":
            if not isinstance(value, np.random.Generator):
                raise DTypeError(f"`np_random` must be a numpy.random.Generator, got {type(value).__name__}")
            return
        if attr_name in _ENV_ATTRS:
            # (Fixed for these envs; setting the driver's would not change get_attr.)
            raise InvalidConfigError(f"`{attr_name}` of the envs of FlapMAVVecEnv is fixed and cannot be set")
        if attr_name in self._driver_fixed:
            raise InvalidConfigError(
                f"`{attr_name}` is fixed when FlapMAVVecEnv is built (it configures or holds the "
                "native driver's state) and cannot be set; pass options to FlapMAVVecEnv(...) instead"
            )
        # All envs share one native driver, so an attribute can only be set for all.
        if idx and sorted(set(idx)) != list(range(self.num_envs)):
            raise InvalidConfigError(
                f"`{attr_name}` is shared by all {self.num_envs} envs of this VecEnv (one native "
                "driver); set it with indices=None"
            )

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        # There are no per-env objects to call: the envs are rows of one native driver.
        self._indices(indices)
        raise NotImplementedError(
            f"env_method({method_name!r}): the envs of FlapMAVVecEnv are rows of one native "
            "driver, not separate env objects; use reset()/step() or the driver (`.driver`)"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]


class ConcatVecEnv(VecEnv):
    """Several FlapMAV VecEnvs (e.g. different tasks) seen by SB3 as one, in order.

    Seeding ``s`` gives part ``k`` the seeds ``s + offset_k + i`` (``offset_k`` = the
    number of envs in the parts before it), so every env has its own seed as in one
    FlapMAVVecEnv."""

    def __init__(self, parts: Sequence[FlapMAVVecEnv]) -> None:
        if isinstance(parts, str | bytes) or not isinstance(parts, Sequence):
            raise DTypeError(f"`parts` must be a list of FlapMAVVecEnv, got {type(parts).__name__}")
        if not parts:
            raise InvalidConfigError("`parts` must hold at least one FlapMAVVecEnv, got an empty list")
        for k, p in enumerate(parts):
            if not isinstance(p, FlapMAVVecEnv):
                raise DTypeError(f"`parts[{k}]` must be a FlapMAVVecEnv, got {type(p).__name__}")
            # One VecEnv twice would be stepped twice per step (its second actions win).
            first = next(j for j, q in enumerate(parts) if q is p)
            if first != k:
                raise InvalidConfigError(
                    f"`parts[{k}]` is `parts[{first}]` again; each part must be its own VecEnv"
                )
        self.parts = list(parts)
        self._bounds = np.cumsum([0] + [p.num_envs for p in self.parts])
        self.render_mode = None
        super().__init__(int(self._bounds[-1]), parts[0].observation_space, parts[0].action_space)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        out: list[int | None] = []
        for k, p in enumerate(self.parts):
            # Env j of the whole gets seed + j, as in one VecEnv (never wrapped).
            out += p.seed(None if seed is None else int(seed) + int(self._bounds[k]))
        return out

    def reset(self) -> VecEnvObs:
        # Every part's options checked before any part resets (indices of the whole).
        _check_no_options(self._options)
        for k, p in enumerate(self.parts):
            _check_no_options(p._options, offset=int(self._bounds[k]))
        self._reset_options()
        obs = [p.reset() for p in self.parts]
        self.reset_infos = [info for p in self.parts for info in p.reset_infos]
        return np.concatenate(obs)

    def step_async(self, actions: np.ndarray) -> None:
        actions = _actions(actions, self.num_envs)
        # Every part checked first: no part takes actions if another would refuse them.
        for p in self.parts:
            p._check_open()
            if not hasattr(p, "_seeded"):
                raise gym.error.ResetNeeded("call reset() before step()")
        for k, p in enumerate(self.parts):
            p.step_async(actions[self._bounds[k] : self._bounds[k + 1]])

    def step_wait(self) -> VecEnvStepReturn:
        if any(p._actions is None for p in self.parts):
            raise _no_pending_step()
        out = [p.step_wait() for p in self.parts]
        obs = np.concatenate([o[0] for o in out])
        reward = np.concatenate([o[1] for o in out])
        dones = np.concatenate([o[2] for o in out])
        infos = [info for o in out for info in o[3]]
        self.reset_infos = [info for p in self.parts for info in p.reset_infos]
        return obs, reward, dones, infos

    def close(self) -> None:
        for p in self.parts:
            p.close()

    def _where(self, indices: VecEnvIndices) -> list[tuple[FlapMAVVecEnv, int]]:
        out = []
        for i in _index_list(indices, self.num_envs):
            k = int(np.searchsorted(self._bounds, i, side="right")) - 1
            out.append((self.parts[k], int(i - self._bounds[k])))
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [p.get_attr(attr_name, j)[0] for p, j in self._where(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        # Attributes live on each part's shared driver, so each part gets all of its
        # envs' indices at once (a part refuses to set one for only some of its envs).
        per_part: dict[int, list[int]] = {}
        for p, j in self._where(indices):
            per_part.setdefault(id(p), []).append(j)
        touched = [(p, per_part[id(p)]) for p in self.parts if id(p) in per_part]
        for p, idx in touched:  # all or nothing: no part changes if one would refuse
            p._check_settable(attr_name, value, idx)
        for p, idx in touched:
            p.set_attr(attr_name, value, idx)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        return [
            p.env_method(method_name, *method_args, indices=j, **method_kwargs)[0]
            for p, j in self._where(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._where(indices)]
