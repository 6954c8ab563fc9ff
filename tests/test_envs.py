"""Gymnasium API: registered ids, checkers, seeding, vector env, SB3 adapter,
residual/LQI equivalence, randomisation, rendering, bad input."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import flapmav_env
from flapmav_env import LQIPolicy, Randomization, errors
from flapmav_env.envs import FlapMAVEnv, FlapMAVVectorEnv
from flapmav_env.errors import InvalidConfigError
from flapmav_env.render import plot_episode

IDS = ["FlapMAV-Hover-v0", "FlapMAV-Track-v0", "FlapMAV-Mission-v0"]


def rollout(
    env: gym.Env, seed: int, steps: int, action: np.ndarray | None = None
) -> tuple[np.ndarray, list[float]]:
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    a = np.zeros(6, np.float32) if action is None else action
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), rewards


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("control", ["residual", "direct"])
def test_checkers_pass(env_id: str, control: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # any checker warning fails the test
        gym_check_env(gym.make(env_id, control=control).unwrapped)
        sb3_check_env(FlapMAVEnv(task=env_id.split("-")[1].lower(), control=control), warn=True)


def _expected_obs(info: dict, integrals: np.ndarray, g: float, b5: float) -> np.ndarray:
    """The documented observation (FlapMAVEnv docstring, OBS_NAMES) from the info of a step at
    which the reference is at rest (its derivatives, the prefilter rates, are zero)."""
    m, ref = info["measured_state"], info["reference"]
    x, y, z, phi, theta, psi, u, v, w, p, q, r = m
    e1, e4, e9, e12 = x - ref[0], y - ref[1], z - ref[2], phi - ref[3]
    errors = [e1, u, integrals[0], e4, v, g * psi, g * r, integrals[1]]
    errors += [e9, w, integrals[2], theta, q - b5 * w, e12, p, integrals[3]]
    highest = [0.0, 0.0, 0.0, 0.0]
    return np.array(errors + highest + list(m[3:12]) + list(info["inputs"] - flapmav_env.TRIM_INPUTS))


def test_observation_layout_matches_the_documented_meaning() -> None:
    """Each of the 35 observation components against its documented meaning, from `info`
    (measured state, reference, applied inputs, times), to float32 rounding: after reset
    and after one step, while the hover reference still rests at the start position (the
    schedule's first point lasts 0.01 s, two wingbeats), and then the tracking errors,
    their integrals, attitude, velocities, rates and inputs after three more steps."""
    from flapmav_env.envs import OBS_NAMES

    assert len(OBS_NAMES) == 35 and OBS_NAMES[20] == "phi (rad)" and OBS_NAMES[29] == "uRW applied"
    k = flapmav_env.lqi_gains()
    g, b5 = k["g"], k["b5"]

    def check(obs: np.ndarray, want: np.ndarray, idx: np.ndarray | slice = slice(None)) -> None:
        assert obs.dtype == np.float32 and obs.shape == (35,)
        got, exp = obs[idx].astype(np.float64), want[idx]
        bad = np.flatnonzero(np.abs(got - exp) > 2**-23 * np.abs(exp) + 1e-30)
        names = [OBS_NAMES[i] for i in np.arange(35)[idx][bad]]
        assert bad.size == 0, f"{names}: obs {got[bad]} vs documented {exp[bad]}"

    env = gym.make("FlapMAV-Hover-v0")
    obs, info = env.reset(seed=3)
    # Preconditions: the reference rests at the start position (nonzero), the measured
    # state is not the true state (the lag-compensated beat mean), inputs are trim.
    assert np.array_equal(info["reference"], info["first_command"])
    assert np.abs(info["reference"][:3]).min() > 1e-3
    assert abs(info["state"][10] - info["measured_state"][10]) > 0.1  # q: within-beat swing
    integrals = np.zeros(4)  # Rectangle rule from the reset: sum of e(t_k) (t_k - t_{k-1}).
    want = _expected_obs(info, integrals, g, b5)
    check(obs, want)
    assert np.all(obs[29:35] == 0.0) and np.all(obs[[2, 7, 10, 15]] == 0.0)
    # One step with a residual: the applied inputs differ from the LQI base's.
    t_prev = info["time_s"]
    obs, _, term, trunc, info = env.step(np.full(6, 0.3, np.float32))
    assert not (term or trunc) and info["time_s"] < 0.01
    assert np.array_equal(info["reference"], info["first_command"])
    assert np.abs(info["inputs"] - info["lqi_inputs"]).min() > 1e-4
    m, ref = info["measured_state"], info["reference"]
    e = np.array([m[0] - ref[0], m[1] - ref[1], m[2] - ref[2], m[3] - ref[3]])
    integrals = integrals + e * (info["time_s"] - t_prev)
    check(obs, _expected_obs(info, integrals, g, b5))
    assert np.all(np.abs(obs[[2, 7, 10, 15]]) > 0)
    # Three more steps: the command has moved to the origin and the reference follows
    # it (rates no longer zero: e2, e5-e7, e10, e13 and 16-19 are not checked here).
    for _ in range(3):
        t_prev = info["time_s"]
        obs, _, term, trunc, info = env.step(np.full(6, -0.2, np.float32))
        assert not (term or trunc)
        m, ref = info["measured_state"], info["reference"]
        e = np.array([m[0] - ref[0], m[1] - ref[1], m[2] - ref[2], m[3] - ref[3]])
        integrals = integrals + e * (info["time_s"] - t_prev)
    assert np.array_equal(info["command"], np.zeros(4))
    assert not np.array_equal(info["reference"], info["first_command"])
    assert np.abs(obs[16:20]).max() > 1e-3  # the reference's highest derivatives act
    at_rest_independent = np.r_[0, 2, 3, 7, 8, 10, 11, 12, 13, 15, 20:35]
    check(obs, _expected_obs(info, integrals, g, b5), at_rest_independent)


def test_seeding_is_reproducible_and_seeds_differ() -> None:
    env = gym.make("FlapMAV-Hover-v0", randomize="default")
    a, ra = rollout(env, 7, 100)
    b, rb = rollout(env, 7, 100)
    c, _ = rollout(env, 8, 100)
    assert np.array_equal(a, b) and ra == rb
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("threads", [1, 2])
def test_vector_env_equals_single_envs(threads: int) -> None:
    n, steps = 11, 60  # two parallel tasks of 6 and 5 envs (`task_size`), each a lockstep group
    venv = gym.make_vec(
        "FlapMAV-Hover-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        randomize="default",
        num_threads=threads,
    )
    assert isinstance(venv.unwrapped, gym.vector.VectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, 6)).astype(np.float32) * 0.2
    obs, _ = venv.reset(seed=100)
    vec, ends = [obs], np.full(n, steps)
    for t in range(steps):
        obs, _, term, trunc, _ = venv.step(actions[t])
        vec.append(obs)
        for i in np.flatnonzero((term | trunc) & (ends == steps)):
            ends[i] = t + 1
    for i in range(n):
        env = gym.make("FlapMAV-Hover-v0", randomize="default")
        o, _ = env.reset(seed=100 + i)
        single = [o]
        for t in range(ends[i]):
            o, *_ = env.step(actions[t, i])
            single.append(o)
        # Up to the end of each env's first episode (the vector env then autoresets).
        assert np.array_equal(np.array(single), np.array(vec)[: ends[i] + 1, i]), f"env {i}"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"task": "hover", "randomize": "default", "duration_s": 0.03},
        {
            "task": "track",
            "control": "direct",
            "randomize": "default",
            "timing": "per_wing",
            "wingbeats_per_step": 3,
            "duration_s": 0.06,
        },
    ],
    ids=["hover-residual", "track-direct-per-wing"],
)
def test_episodes_after_autoresets_do_not_depend_on_num_envs_or_threads(kwargs: dict) -> None:
    """Many short episodes: envs 0-3 of 4 envs on one thread and of 17 envs on two threads
    (tasks of 8, 8 and 1: full lockstep groups) give the same bits in every episode after
    the first, and env 0 equals a single env that continues its own stream after each end.
    Actions depend on (env, step) only."""
    steps, keep = 40, 4

    def action(i: int, t: int) -> np.ndarray:
        return np.random.default_rng([i, t]).uniform(-1, 1, 6).astype(np.float32)

    def rows(n: int, threads: int) -> tuple[list[list[tuple]], int]:
        venv = FlapMAVVectorEnv(n, num_threads=threads, **kwargs)
        obs, info = venv.reset(seed=123)
        out = [[(obs[i].tobytes(), info["state"][i].tobytes())] for i in range(keep)]
        ends = 0
        for t in range(steps):
            obs, r, term, trunc, info = venv.step(np.stack([action(i, t) for i in range(n)]))
            ends += int((term | trunc)[:keep].sum())
            for i in range(keep):
                out[i].append(
                    (obs[i].tobytes(), float(r[i]), bool(term[i]), bool(trunc[i]), info["state"][i].tobytes())
                )
        return out, ends

    small, ends = rows(4, 1)
    assert ends >= 3 * keep  # at least three autoresets per env on average
    large, _ = rows(17, 2)
    for i in range(keep):
        assert large[i] == small[i], f"env {i}"
    env = FlapMAVEnv(**kwargs)
    obs, info = env.reset(seed=123)
    single, done = [(obs.tobytes(), info["state"].tobytes())], False
    for t in range(steps):
        if done:  # the vector env's NEXT_STEP autoreset: this step only resets
            obs, info = env.reset()
            single.append((obs.tobytes(), 0.0, False, False, info["state"].tobytes()))
            done = False
            continue
        obs, r, term, trunc, info = env.step(action(0, t))
        single.append((obs.tobytes(), float(r), bool(term), bool(trunc), info["state"].tobytes()))
        done = term or trunc
    assert single == small[0]


def test_autoreset_next_step_and_isolation() -> None:
    venv = gym.make_vec(
        "FlapMAV-Hover-v0", num_envs=3, vectorization_mode="vector_entry_point", duration_s=0.02
    )
    venv.reset(seed=1)
    steps = 0
    while True:
        _, _, term, trunc, info = venv.step(np.zeros((3, 6), np.float32))
        steps += 1
        if (term | trunc).any():
            break
    assert trunc.all() and steps == 4  # 0.02 s at 241 Hz after the warm-up beat
    obs, reward, term, trunc, info = venv.step(np.zeros((3, 6), np.float32))
    assert info["episode_start"].all() and np.all(reward == 0) and not (term | trunc).any()
    # A diverging env terminates without disturbing the others.
    venv = gym.make_vec(
        "FlapMAV-Hover-v0", num_envs=2, vectorization_mode="vector_entry_point", control="direct"
    )
    ref = gym.make("FlapMAV-Hover-v0", control="direct")
    venv.reset(seed=5)
    ref.reset(seed=5)
    a = np.zeros((2, 6), np.float32)
    a[1] = [1, -1, 1, -1, -1, 1]  # violent asymmetric flapping in env 1
    for _ in range(30):
        obs, _, term, _, info = venv.step(a)
        r_obs, *_ = ref.step(a[0])
        assert np.array_equal(obs[0], r_obs)
        if term[1]:
            break
    # (The spin-up of violent yaw flapping trips the rate limit first.)
    assert term[1] and info["termination_reason"][1] == "rate"


def test_residual_zero_is_the_thesis_controller_and_lqi_policy_matches() -> None:
    res = gym.make("FlapMAV-Mission-v0", control="residual", duration_s=3.0)
    direct = gym.make("FlapMAV-Mission-v0", control="direct", duration_s=3.0)
    policy = LQIPolicy(direct)
    _, ri = res.reset(seed=0)
    obs, di = direct.reset(seed=0)
    for _ in range(400):
        # The residual base is the LQI policy's output, bit for bit.
        assert np.array_equal(policy.inputs(di)[0], ri["lqi_inputs"])
        base = ri["lqi_inputs"]
        _, _, t1, u1, ri = res.step(np.zeros(6, np.float32))
        obs, _, _, _, di = direct.step(policy(obs, di))
        # Zero residual applies exactly the base the step started from.
        assert np.array_equal(ri["inputs"], base)
        np.testing.assert_array_equal(di["state"], ri["state"])
        if t1 or u1:
            break


def test_lqi_policy_on_the_sb3_adapter_is_the_residual_base() -> None:
    """LQIPolicy in direct mode flies what zero residuals fly, across the adapter's
    same-step resets too (its `reset_info` starts the new episode's controller)."""
    from flapmav_env.sb3 import FlapMAVVecEnv

    kw = {"task": "hover", "randomize": "default", "duration_s": 0.1, "seed": 5}
    direct, residual = FlapMAVVecEnv(3, control="direct", **kw), FlapMAVVecEnv(3, control="residual", **kw)
    policy = LQIPolicy(direct)
    obs, infos = direct.reset(), direct.reset_infos
    residual.reset()
    resets, worst = 0, 0.0
    for _ in range(60):
        obs, _, done, infos = direct.step(policy(obs, infos))
        _, _, done_r, infos_r = residual.step(np.zeros((3, 6), np.float32))
        assert np.array_equal(done, done_r)
        resets += int(done.sum())
        for d, r in zip(infos, infos_r, strict=True):
            worst = max(worst, float(np.abs(d["state"][:3] - r["state"][:3]).max()))
            if "reset_info" in d:
                assert d["reset_info"]["episode_start"] and not d["episode_start"]
    # (The adapter passes float32 actions: direct-mode inputs are rounded to ~1e-8.)
    assert resets >= 6 and worst < 1e-8, (resets, worst)
    with pytest.raises(TypeError, match="vector_entry_point"):
        LQIPolicy(gym.make_vec("FlapMAV-Hover-v0", num_envs=2, vectorization_mode="sync", control="direct"))


def test_lqi_policy_refuses_infos_of_another_number_of_envs() -> None:
    """A list of SB3 infos of the wrong length (e.g. another VecEnv's) is named as such
    rather than failing in a reshape (the rows would not line up with the envs)."""
    from flapmav_env.sb3 import FlapMAVVecEnv

    venv = FlapMAVVecEnv(2, control="direct", seed=0)
    obs, infos = venv.reset(), venv.reset_infos
    policy = LQIPolicy(venv)
    for bad in (infos[:1], [*infos, infos[0]]):
        with pytest.raises(ValueError, match=rf"^expected 2 infos, got {len(bad)}$"):
            policy(obs, bad)
    assert policy(obs, infos).shape == (2, 6)


def test_mission_losses_in_the_first_20_s_are_the_documented_share() -> None:
    """docs/envs.md: 6 of 48 default draws (seed 0) lost by the zero-residual LQI in 20 s."""
    from flapmav_env.envs import FlapMAVVectorEnv

    n = 48
    venv = FlapMAVVectorEnv(n, task="mission", randomize="default", duration_s=20.0)
    venv.reset(seed=0)
    lost, done = np.zeros(n, bool), np.zeros(n, bool)
    while not done.all():
        _, _, term, trunc, _ = venv.step(np.zeros((n, 6), np.float32))
        lost |= term & ~done
        done |= term | trunc
    assert lost.sum() == 6


def test_mission_env_meets_lqi_envelopes() -> None:
    for randomize in (None, "thesis_perturbed"):
        env = gym.make("FlapMAV-Mission-v0", randomize=randomize)
        env.reset(seed=0)
        worst = np.zeros(4)
        theta = 0.0
        while True:
            _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
            err = np.abs(info["state"][:4] - info["reference"])
            worst = np.maximum(worst, err)
            theta = max(theta, abs(info["state"][4]))
            if term or trunc:
                break
        assert trunc and not term, info["termination_reason"]
        assert info["time_s"] >= 120.0 - 1e-6
        assert (
            worst[0] <= 0.02 and worst[1] <= 0.05 and worst[2] <= 0.1 and worst[3] <= 0.06 and theta <= 0.04
        )


def test_randomization_draws_are_reported_and_validated() -> None:
    env = gym.make("FlapMAV-Hover-v0", randomize="default")
    _, info = env.reset(seed=3)
    p = info["draw"]["params"]
    assert 0.7 * 9e-5 <= p["mass_kg"] <= 1.3 * 9e-5 and 0.05 <= p["patch_width_rad"] <= 0.15
    with pytest.raises(errors.InvalidConfigError, match="mass_rel"):
        Randomization(mass_rel=2.0)
    with pytest.raises(errors.InvalidConfigError, match="eps_range_rad"):
        Randomization(eps_range_rad=(0.2, 0.1))
    with pytest.raises(errors.InvalidConfigError, match="randomize"):
        gym.make("FlapMAV-Hover-v0", randomize="extreme")


def test_a_reported_draw_is_the_callers_copy() -> None:
    # Changing one step's info["draw"] must not change what later steps report.
    env = gym.make("FlapMAV-Hover-v0", randomize="default")
    _, info = env.reset(seed=3)
    mass, offset = info["draw"]["params"]["mass_kg"], info["draw"]["initial_offset"].copy()
    _, _, _, _, info = env.step(np.zeros(6, np.float32))
    info["draw"]["params"]["mass_kg"] = -1.0
    info["draw"]["initial_offset"][:] = np.nan
    _, _, _, _, info = env.step(np.zeros(6, np.float32))
    assert info["draw"]["params"]["mass_kg"] == mass
    assert np.array_equal(info["draw"]["initial_offset"], offset)


@pytest.mark.parametrize("task", ["hover", "track", "mission"])
def test_reference_starts_at_the_vehicles_start(task: str) -> None:
    from flapmav_env._core import thesis_mission_schedule
    from flapmav_env.envs import TASKS

    env = gym.make(f"FlapMAV-{task.capitalize()}-v0", randomize="default")
    _, info = env.reset(seed=11)
    offset = np.asarray(info["draw"]["initial_offset"])
    assert np.abs(offset[:4]).max() > 0
    # The first reference is the start position and heading: no initial step into the gains.
    np.testing.assert_allclose(info["reference"], offset[:4], rtol=0, atol=1e-12)
    # Without an initial offset the schedule is exactly the task's own.
    sched = TASKS[task].schedule(np.random.default_rng(0), np.zeros(12))
    if task == "mission":
        assert sched == [(t, list(c)) for t, c in thesis_mission_schedule()]
    else:
        assert sched[0] == (0.0, [0.0, 0.0, 0.0, 0.0])


def test_bad_actions_and_kwargs() -> None:
    env = gym.make("FlapMAV-Hover-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(errors.ShapeError):
        env.step(np.zeros(5, np.float32))
    with pytest.raises(errors.DTypeError):
        env.step(np.zeros(6, dtype=np.int64))
    with pytest.raises(errors.InvalidInputError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0, 0, 0], np.float32))
    with pytest.raises(errors.InvalidConfigError, match="unknown env argument"):
        gym.make("FlapMAV-Hover-v0", colour="red")
    with pytest.raises(errors.InvalidConfigError, match="control"):
        gym.make("FlapMAV-Hover-v0", control="joystick")
    with pytest.raises(errors.InvalidConfigError, match="wingbeats_per_step"):
        gym.make("FlapMAV-Hover-v0", wingbeats_per_step=0)
    venv = gym.make_vec("FlapMAV-Hover-v0", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with pytest.raises(errors.ShapeError):
        venv.step(np.zeros((3, 6), np.float32))


def test_render_and_plot(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = gym.make("FlapMAV-Hover-v0", render_mode="rgb_array")
    env.reset(seed=0)
    infos = []
    for _ in range(20):
        *_, info = env.step(np.zeros(6, np.float32))
        infos.append(info)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    plot_episode(infos, tmp_path / "episode.png")
    assert (tmp_path / "episode.png").stat().st_size > 10_000


def test_wingbeats_per_step() -> None:
    # Zero direct action is u = 0: four right-wing cycles at the carrier, the design's ω*.
    env = gym.make("FlapMAV-Hover-v0", wingbeats_per_step=4, control="direct")
    _, info0 = env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(6, np.float32))
    w = flapmav_env.VehicleParams.nominal().omega_star_rad_s()
    assert info["time_s"] - info0["time_s"] == pytest.approx(4 * 2 * np.pi / w, rel=1e-12)


def test_actions_map_to_inputs_as_documented() -> None:
    """Residual: inputs = the LQI base the step starts from + G1⁺(s_v ⊙ a[0:4]) +
    G2(s_n ⊙ a[4:6]) (Eq. 6.11 allocation, the design's normal form); direct: u = 0.9·a,
    amplitude = 0.5 + 0.5·a, exactly."""
    nf = flapmav_env.normal_form(flapmav_env.VehicleParams.nominal())
    scale = np.array([0.5, 2.0, 0.5, 2.0, 0.005, 0.005])  # the documented defaults
    rng = np.random.default_rng(0)
    env = gym.make("FlapMAV-Hover-v0", control="residual")
    _, info = env.reset(seed=1)
    for _ in range(5):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        s_a = scale * a.astype(np.float64)
        want = info["lqi_inputs"] + nf["G1_pinv"] @ s_a[:4] + nf["G2"] @ s_a[4:]
        _, _, _, _, info = env.step(a)
        assert not info["saturated"]
        np.testing.assert_allclose(info["inputs"], want, rtol=1e-12, atol=0)
    env = gym.make("FlapMAV-Hover-v0", control="direct")
    env.reset(seed=1)
    a = rng.uniform(-1, 1, 6).astype(np.float32)
    _, _, _, _, info = env.step(a)
    ad = a.astype(np.float64)
    np.testing.assert_array_equal(info["inputs"], np.r_[0.9 * ad[:2], 0.5 + 0.5 * ad[2:]])


def test_sb3_vecenv_and_ppo_smoke() -> None:
    from stable_baselines3 import PPO

    from flapmav_env.sb3 import FlapMAVVecEnv

    venv = FlapMAVVecEnv(4, task="hover", randomize="default", seed=0)
    obs = venv.reset()
    assert obs.shape == (4, 35) and obs.dtype == np.float32
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 6)


def test_episodes_end_on_the_envs_clock_whatever_the_beat_rate() -> None:
    # No registered step limit: a fixed step count would cut faster-beating draws and
    # `duration_s` overrides short (the old limit was 738 steps for Hover's 3 s).
    for env_id in IDS:
        assert gym.spec(env_id).max_episode_steps is None
    env = gym.make("FlapMAV-Hover-v0", duration_s=3.2)
    env.reset(seed=0)
    steps, trunc, info = 0, False, {}
    while not trunc:
        _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        assert not term
        steps += 1
    assert info["time_s"] >= 3.2 - 1 / 240 and steps > 738
    # A heavier draw beats faster (~275 Hz at 1.3 m) and needs more steps for the
    # same 3 s: it runs to its full duration too.
    env = gym.make("FlapMAV-Hover-v0", randomize=Randomization(mass_scale=1.3))
    env.reset(seed=0)
    steps, trunc = 0, False
    while not trunc:
        _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        assert not term
        steps += 1
    assert steps > 738 and 3.0 <= info["time_s"] < 3.0 + 1 / 250


def test_vector_info_reports_draws_where_episodes_start() -> None:
    venv = gym.make_vec(
        "FlapMAV-Hover-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        randomize="default",
        duration_s=0.02,
    )
    _, info = venv.reset(seed=4)
    single = gym.make("FlapMAV-Hover-v0", randomize="default", duration_s=0.02)
    _, sinfo = single.reset(seed=5)
    assert info["_draw"].all() and info["draw"][1]["params"] == sinfo["draw"]["params"]
    _, _, _, _, info = venv.step(np.zeros((2, 6), np.float32))
    assert not info["_draw"].any() and all(d is None for d in info["draw"])
    trunc = np.zeros(2, bool)
    while not trunc.all():
        _, _, _, trunc, info = venv.step(np.zeros((2, 6), np.float32))
    _, _, _, _, info = venv.step(np.zeros((2, 6), np.float32))  # the autoreset step
    assert info["_draw"].all() and info["draw"][0]["params"] != sinfo["draw"]["params"]


def test_reset_options_and_order_are_enforced() -> None:
    with pytest.raises(errors.InvalidConfigError, match="options"):
        gym.make("FlapMAV-Hover-v0").reset(seed=0, options={"reset_mask": np.ones(1, bool)})
    venv = flapmav_env.FlapMAVVectorEnv(2)
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((2, 6), np.float32))
    with pytest.raises(errors.InvalidConfigError, match="options"):
        venv.reset(seed=0, options={"reset_mask": np.ones(2, bool)})
    with pytest.raises(gym.error.ResetNeeded):
        gym.make("FlapMAV-Hover-v0").unwrapped.step(np.zeros(6, np.float32))


def test_an_ended_episode_or_a_closed_env_refuses_to_step() -> None:
    """After a terminal step the single env wants reset(); after close() every env refuses."""
    env = gym.make("FlapMAV-Hover-v0", control="direct", duration_s=0.02)
    env.reset(seed=0)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated) and steps < 20:
        _, _, terminated, truncated, _ = env.step(np.zeros(6, np.float32))
        steps += 1
    assert truncated and not terminated and steps == 4  # 0.02 s at ~241 Hz: the 4th wingbeat
    with pytest.raises(gym.error.ResetNeeded, match="ended \\(truncated\\)"):
        env.step(np.zeros(6, np.float32))
    env.reset(seed=0)
    flip = np.array([1, -1, 1, 0, 1, 0], np.float32)  # full opposite rates: a rate runaway
    for _ in range(20):
        _, _, terminated, _, info = env.step(flip)
        if terminated:
            break
    assert terminated and info["termination_reason"] == "rate"
    with pytest.raises(gym.error.ResetNeeded, match="ended \\(terminated\\)"):
        env.step(flip)
    env.reset(seed=1)
    env.step(np.zeros(6, np.float32))  # a reset clears it
    env.close()
    for call in (lambda: env.step(np.zeros(6, np.float32)), lambda: env.reset(seed=0)):
        with pytest.raises(gym.error.ClosedEnvironmentError):
            call()
    from flapmav_env.sb3 import ConcatVecEnv, FlapMAVVecEnv

    concat = ConcatVecEnv([FlapMAVVecEnv(1), FlapMAVVecEnv(1)])
    for v in (flapmav_env.FlapMAVVectorEnv(2), FlapMAVVecEnv(2), concat):
        v.reset()
        v.close()
        with pytest.raises(gym.error.ClosedEnvironmentError):
            v.step(np.zeros((2, 6), np.float32))
        with pytest.raises(gym.error.ClosedEnvironmentError):
            v.reset()


def test_sb3_adapter_rejects_bad_actions_and_arguments() -> None:
    from flapmav_env.sb3 import FlapMAVVecEnv

    with pytest.raises(errors.InvalidConfigError, match="unknown env argument `colour`"):
        FlapMAVVecEnv(2, colour=1)
    with pytest.raises(errors.InvalidConfigError, match="render"):
        FlapMAVVecEnv(2, render_mode="rgb_array")
    venv = FlapMAVVecEnv(2, seed=0)
    venv.reset()
    with pytest.raises(errors.ShapeError, match=r"\(2, 6\)"):
        venv.step_async(np.zeros(12, np.float32))  # 12 values, but not (2, 6)
    # A reset cancels a pending step_async (SB3's contract): no old action is flown.
    venv.step_async(np.ones((2, 6), np.float32))
    venv.reset()
    with pytest.raises(RuntimeError, match="no pending actions"):
        venv.step_wait()


def test_a_concatenated_vec_env_refuses_a_nan_before_any_part_steps() -> None:
    """A NaN in the second part's rows used to be found by that part only, after the
    first part had stepped, and was named by the part's own row."""
    from flapmav_env.sb3 import ConcatVecEnv, FlapMAVVecEnv

    c = ConcatVecEnv([FlapMAVVecEnv(2), FlapMAVVecEnv(2)])
    c.reset()
    a = np.zeros((4, 6), np.float32)
    a[3, 0] = np.nan
    with pytest.raises(errors.InvalidInputError, match=r"`actions`\[3, 0\] = NaN: must be finite"):
        c.step_async(a)
    a[3, 0] = np.inf
    with pytest.raises(errors.InvalidInputError, match=r"`actions`\[3, 0\] = inf"):
        c.step(a)
    # No part took a step: the next step is the first of every env.
    _, _, _, infos = c.step(np.zeros((4, 6), np.float32))
    times = [info["time_s"] for info in infos]  # (each drawn vehicle beats at its own rate)
    assert 0 < min(times) and max(times) < 1.1 * min(times), times


def test_the_drawn_vehicle_is_the_one_flown() -> None:
    # A 20 % heavier vehicle than the (nominal) controller design: the LQI's integrators
    # must raise the steady inputs until (1 + u)·a = 0.5·sqrt(1.2) (lift ∝ W² a², per
    # unit trim); if the reported draw were not the simulated one they would stay at trim.
    steady = {}
    for scale in (1.0, 1.2):
        env = gym.make("FlapMAV-Hover-v0", randomize=Randomization(mass_scale=scale))
        _, info = env.reset(seed=0)
        assert info["draw"]["params"]["mass_kg"] == pytest.approx(9e-5 * scale)
        inputs = []
        for _ in range(600):
            _, _, term, _, info = env.step(np.zeros(6, np.float32))
            assert not term
            inputs.append(info["inputs"])
        steady[scale] = np.mean(inputs[-100:], axis=0)
    u, a = steady[1.2][:2].mean(), steady[1.2][2:].mean()
    assert abs(steady[1.0][2:].mean() - 0.5) < 1e-3 and abs(steady[1.0][:2].mean()) < 1e-3
    assert (1 + u) * a == pytest.approx(0.5 * np.sqrt(1.2), rel=2e-3), (u, a)


def test_vector_seed_list_none_entries_continue_their_streams() -> None:
    """A None entry of a seed list keeps that env's stream going (as a single env's
    reset() does), so the call repeats bit for bit; NumPy integers are accepted."""

    def run() -> tuple[np.ndarray, float]:
        venv = FlapMAVVectorEnv(2, randomize="default", duration_s=0.02)
        venv.reset(seed=[0, np.int64(1)])
        obs, info = venv.reset(seed=[5, None])
        return obs, info["draw"][1]["params"]["mass_kg"]

    (o1, m1), (o2, m2) = run(), run()
    assert np.array_equal(o1, o2) and m1 == m2
    single = gym.make("FlapMAV-Hover-v0", randomize="default", duration_s=0.02)
    single.reset(seed=1)
    so, sinfo = single.reset()
    assert np.array_equal(o1[1], so) and m1 == sinfo["draw"]["params"]["mass_kg"]
    venv = FlapMAVVectorEnv(2)
    venv.reset(seed=3)
    # Each env's seed, as SyncVectorEnv reports it (tests/test_episode_contract.py).
    assert venv.np_random_seed == (3, 4)
    for bad in ([1, -2], [1, 2.5], [1, True], [1], 1.5):
        with pytest.raises(InvalidConfigError, match="seed"):
            venv.reset(seed=bad)  # type: ignore[arg-type]


def test_api_audit_findings_stay_fixed() -> None:
    """Session 17's Gymnasium/SB3 conformance audit, against DummyVecEnv,
    SyncVectorEnv and TimeLimit behaviour."""
    from flapmav_env.sb3 import ConcatVecEnv, FlapMAVVecEnv

    # ConcatVecEnv.set_attr over multi-env parts (each part gets all its indices),
    # all or nothing.
    c = ConcatVecEnv([FlapMAVVecEnv(2), FlapMAVVecEnv(2, task="mission")])
    c.set_attr("note", 1)
    assert c.get_attr("note") == [1, 1, 1, 1] and c.get_attr("note", -1) == [1]
    with pytest.raises(InvalidConfigError, match="shared by all 2 envs"):
        c.set_attr("note", 5, indices=[0, 1, 2])
    assert c.get_attr("note") == [1, 1, 1, 1]  # part 0 was not changed either
    with pytest.raises(InvalidConfigError, match=r"\[-4, 3\], got 4"):
        c.get_attr("note", 4)
    # Indices: negative ones count from the end (DummyVecEnv's list indexing); an
    # empty list sets nothing; a float is a clear error.
    v = FlapMAVVecEnv(2)
    assert v.env_is_wrapped(gym.Wrapper, indices=[-1, -2]) == [False, False]
    v.set_attr("note", 3, indices=[])
    assert not hasattr(v.driver, "note")
    with pytest.raises(InvalidConfigError, match="`indices` must be None, an integer or an iterable"):
        v.get_attr("task", indices=1.0)  # type: ignore[arg-type]
    # Any iterable of integers, as SB3's VecEnvIndices (a set, a generator, dict keys).
    for it in ({1}, (i for i in [1]), {1: None}.keys()):
        assert [t.name for t in v.get_attr("task", indices=it)] == ["hover"]
    g1 = np.random.default_rng(11)
    v.set_attr("np_random", g1, indices=(i for i in [0]))  # (a generator is read once)
    assert v.get_attr("np_random")[0] is g1
    with pytest.raises(InvalidConfigError, match="`indices` must be None"):
        v.get_attr("task", indices="1")  # type: ignore[arg-type]
    # Per-env attributes: np_random is replaced per env, the fixed ones refuse.
    g = np.random.default_rng(7)
    v.set_attr("np_random", g, indices=[1])
    assert v.get_attr("np_random")[1] is g and v.get_attr("np_random")[0] is not g
    with pytest.raises(errors.DTypeError, match=r"numpy\.random\.Generator"):
        v.set_attr("np_random", 7)
    for name in ("render_mode", "spec", "metadata"):
        with pytest.raises(InvalidConfigError, match=f"`{name}`.*cannot be set"):
            v.set_attr(name, None)
    # SB3's set_options is refused at reset, not dropped; clearing them recovers.
    v.set_options({"reset_mask": [True, False]})
    with pytest.raises(InvalidConfigError, match="reset options are not used"):
        v.reset()
    v.set_options(None)
    v.reset()
    c.parts[1].set_options([{}, {"x": 1}])
    with pytest.raises(InvalidConfigError, match=r"env 3 got keys \['x'\]"):
        c.reset()  # the index in the whole ConcatVecEnv
    # reset_infos follows autoresets with its own copy, as DummyVecEnv's.
    for venv in (
        FlapMAVVecEnv(1, control="direct", seed=0),
        ConcatVecEnv([FlapMAVVecEnv(1, control="direct")]),
    ):
        venv.seed(0)
        venv.reset()
        first = venv.reset_infos[0]
        for _ in range(200):
            _, _, done, infos = venv.step(np.ones((1, 6), np.float32))
            if done[0]:
                break
        new, reported = venv.reset_infos[0], infos[0]["reset_info"]
        assert done[0] and new is not first and new is not reported
        assert new["time_s"] == reported["time_s"] and np.array_equal(new["state"], reported["state"])
    # The native vector env against SyncVectorEnv over the single env (both NEXT_STEP):
    # env 0 crashes at step k, env 1 flies on.
    probe = gym.make("FlapMAV-Hover-v0", control="direct")
    probe.reset(seed=0)
    k = next(n for n in range(1, 500) if probe.step(np.ones(6, np.float32))[2])

    def pair(**kw: object) -> tuple[gym.vector.VectorEnv, gym.vector.VectorEnv]:
        envs = tuple(
            gym.make_vec("FlapMAV-Hover-v0", num_envs=2, vectorization_mode=m, control="direct", **kw)
            for m in ("vector_entry_point", "sync")
        )
        for e in envs:
            e.reset(seed=0)
        return envs

    def same(got: tuple, want: tuple) -> None:  # type: ignore[type-arg]
        for g_, w_ in zip(got[:4], want[:4], strict=True):
            assert np.array_equal(g_, w_)
        assert list(got[4]["termination_reason"]) == list(want[4]["termination_reason"])

    a = np.zeros((2, 6), np.float32)
    a[0] = 1.0
    a[1] = [0.0, 0.0, 0.02, 0.02, 0.02, 0.02]  # a mild action (rows are not all zeroed)
    # max_episode_steps truncates like TimeLimit, also when it coincides with a
    # termination (env 0) and on a plain time-out (env 1); the reset step clears it.
    native, sync = pair(max_episode_steps=k)
    for _ in range(k):
        got, want = native.step(a), sync.step(a)
        same(got, want)
    assert got[2].tolist() == [True, False] and got[3].tolist() == [True, True]
    # The step that resets a row ignores that row's action values (a NaN here), as
    # SyncVectorEnv; a NaN in a running row still raises.
    native, sync = pair()
    for _ in range(k):
        same(native.step(a), sync.step(a))
    b = a.copy()
    b[0] = np.nan
    with pytest.raises(errors.InvalidInputError):
        native.step(b[::-1].copy())  # the NaN in running env 1
    got, want = native.step(b), sync.step(b)
    same(got, want)
    assert got[4]["episode_start"].tolist() == [True, False] and got[3].tolist() == [False, False]
    # termination_reason is None while an episode runs, as SyncVectorEnv reports it.
    assert list(got[4]["termination_reason"]) == [None, None]
    for _ in range(3):
        same(native.step(a), sync.step(a))
    with pytest.raises(InvalidConfigError, match=r"allowed: .*max_episode_steps"):
        FlapMAVVectorEnv(1, speed=1)


def test_sb3_adapter_episode_returns_and_terminal_observation() -> None:
    """Each finished episode reports its own return and its own last observation (not the
    replacing episode's), as SB3's Monitor and DummyVecEnv do."""
    from flapmav_env.sb3 import FlapMAVVecEnv

    venv = FlapMAVVecEnv(1, duration_s=0.02, seed=0)
    venv.reset()
    total, ends = 0.0, []
    for _ in range(12):
        obs, rew, done, infos = venv.step(np.zeros((1, 6), np.float32))
        total += float(rew[0])
        if done[0]:
            ends.append((total, infos[0]["episode"]["r"]))
            assert not np.array_equal(infos[0]["terminal_observation"], obs[0])
            total = 0.0
    assert len(ends) >= 2
    for want, got in ends:
        assert got == pytest.approx(want, rel=1e-6)


def test_sb3_adapter_marks_time_limit_ends_as_dummy_vec_env() -> None:
    """SB3 bootstraps the value of a truncated episode from `terminal_observation` and
    of no terminated one: `TimeLimit.truncated` must be True exactly for an end at the
    time limit without termination (also when both happen on the same step), and is
    set (False) on every other step, as DummyVecEnv sets it."""
    from flapmav_env.sb3 import FlapMAVVecEnv

    # A real time-limit end: 0.02 s is 4 steps of hover at zero residual.
    venv = FlapMAVVecEnv(1, duration_s=0.02, seed=0)
    venv.reset()
    for k in range(4):
        obs, _, done, infos = venv.step(np.zeros((1, 6), np.float32))
        assert bool(done[0]) == (k == 3) and infos[0]["TimeLimit.truncated"] == (k == 3)
    assert infos[0]["TimeLimit.truncated"] is True and infos[0]["termination_reason"] is None
    assert infos[0]["terminal_observation"].shape == obs[0].shape

    # Flags forced on one step of a real driver: time limit only, termination only,
    # both at once, neither.
    venv = FlapMAVVecEnv(4, seed=0)
    venv.reset()
    real_step = venv.driver.step

    def forced(actions: np.ndarray) -> dict:
        rep = real_step(actions)
        rep["time_up"] = np.array([True, False, True, False])
        rep["terminated"] = np.array([False, True, True, False])
        return rep

    venv.driver.step = forced  # type: ignore[method-assign]
    _, _, done, infos = venv.step(np.zeros((4, 6), np.float32))
    assert done.tolist() == [True, True, True, False]
    assert [infos[i]["TimeLimit.truncated"] for i in range(3)] == [True, False, False]
    assert all("terminal_observation" in infos[i] and "reset_info" in infos[i] for i in range(3))
    assert infos[3]["TimeLimit.truncated"] is False and "terminal_observation" not in infos[3]


def test_render_body_axes_follow_the_documented_frames() -> None:
    """The rendered body axes are the columns of R_I^Bᵀ (docs/model.md: body x up, y to
    the right wing, z = x × y): identity at zero attitude, one axis held by a 90° turn
    about it, and R_I^B = R_z(ψ) R_y(θ) R_x(φ) at a general attitude."""
    from flapmav_env.render import _body_axes

    def axes(phi: float, theta: float, psi: float) -> np.ndarray:
        s = np.zeros(12)
        s[3:6] = phi, theta, psi
        return _body_axes(s)

    q = np.pi / 2
    np.testing.assert_array_equal(axes(0.0, 0.0, 0.0), np.eye(3))
    # Columns are body x, y, z in inertial (x up, y, z) coordinates.
    np.testing.assert_allclose(axes(q, 0, 0), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)  # heading
    np.testing.assert_allclose(axes(0, q, 0), [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)  # x tips to -z
    np.testing.assert_allclose(axes(0, 0, q), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)  # x tips to +y

    def rx(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])

    def ry(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])

    def rz(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])

    phi, theta, psi = 0.3, -0.4, 0.7
    b = axes(phi, theta, psi)
    np.testing.assert_allclose(b, (rz(psi) @ ry(theta) @ rx(phi)).T, atol=1e-15)
    np.testing.assert_allclose(np.cross(b[:, 0], b[:, 1]), b[:, 2], atol=1e-15)  # right-handed


def test_a_task_other_than_the_ids_is_refused() -> None:
    """gym.make merges a caller's `task=` over the registered one: it built a Track env
    under the Hover id (session-25 review); now the id's own task passes, another is refused."""
    assert gym.make("FlapMAV-Hover-v0", task="hover").unwrapped.driver.task.name == "hover"
    with pytest.raises(InvalidConfigError, match="make 'FlapMAV-Track-v0' instead"):
        gym.make("FlapMAV-Hover-v0", task="track")
    with pytest.raises(InvalidConfigError, match="whose task is 'mission'"):
        gym.make_vec("FlapMAV-Mission-v0", num_envs=2, vectorization_mode="vector_entry_point", task="hover")
    for env_id, task in (("FlapMAV-Track-v0", "track"), ("FlapMAV-Mission-v0", "mission")):
        assert gym.make(env_id).unwrapped.driver.task.name == task
        venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
        assert isinstance(venv, FlapMAVVectorEnv) and venv.driver.task.name == task


def test_the_vector_envs_np_random_is_each_envs_episode_generator() -> None:
    """As `SyncVectorEnv`'s: a tuple of the per-env generators that draw the episodes
    (it was the vector env's own, unused generator, so seeding code written for
    `SyncVectorEnv` silently controlled nothing), read-only, and after
    `reset(seed=s)` env i's is a single env's generator seeded s + i."""
    v = gym.make_vec("FlapMAV-Hover-v0", num_envs=3, vectorization_mode="vector_entry_point")
    s = gym.make_vec("FlapMAV-Hover-v0", num_envs=3, vectorization_mode="sync")
    for e in (v, s):
        e.reset(seed=5)
        assert e.np_random_seed == (5, 6, 7)
    assert isinstance(v.np_random, tuple) and len(v.np_random) == 3
    single = gym.make("FlapMAV-Hover-v0")
    single.reset(seed=6)
    assert v.np_random[1].random() == single.unwrapped.np_random.random()
    with pytest.raises(AttributeError):
        v.np_random = np.random.default_rng(1)  # type: ignore[misc]


def _same(a: object, b: object) -> bool:
    """Equal in type and value, bit for bit (arrays, dicts of them, scalars)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            type(a) is type(b) and a.dtype == b.dtype and a.tobytes() == b.tobytes()  # type: ignore[union-attr]
        )
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


def test_the_sb3_adapter_builds_only_the_info_keys_asked_for() -> None:
    """`info_keys=()` (what `flapmav train` uses) leaves SB3's own keys only and flies
    the same episodes; a subset keeps exactly those keys with the full info's values;
    an unknown key is refused naming the allowed ones."""
    from flapmav_env.envs import INFO_KEYS
    from flapmav_env.sb3 import FlapMAVVecEnv

    full, lean, some = (
        FlapMAVVecEnv(2, seed=3, duration_s=0.03, info_keys=k) for k in (None, (), ["time_s"])
    )
    outs = [v.reset() for v in (full, lean, some)]
    assert set(full.reset_infos[0]) == set(INFO_KEYS) and lean.reset_infos[0] == {}
    assert some.reset_infos[1] == {"time_s": full.reset_infos[1]["time_s"]}
    a = np.full((2, 6), 0.1, np.float32)
    ended = 0
    for _ in range(8):  # through the time limit at step 7 and its same-step reset
        steps = [v.step(a) for v in (full, lean, some)]
        ended += int(steps[0][2].sum())
        for s in steps[1:]:
            np.testing.assert_array_equal(s[0], steps[0][0])
            np.testing.assert_array_equal(s[1], steps[0][1])
        for i in range(2):
            f, le, so = (s[3][i] for s in steps)
            sb3 = {k for k in f if k not in INFO_KEYS}
            assert set(le) == sb3 and set(so) == sb3 | {"time_s"}
            assert so["time_s"] == f["time_s"]
            if "terminal_observation" in f:
                np.testing.assert_array_equal(le["terminal_observation"], f["terminal_observation"])
                assert le["reset_info"] == {} and le["TimeLimit.truncated"]
    assert ended == 2 and all(np.array_equal(o, outs[0]) for o in outs)
    # Each key built alone (how a subset is built) is the whole info's value.
    from flapmav_env.envs import _INFO_VALUES

    assert tuple(_INFO_VALUES) == INFO_KEYS
    last = full.driver.last_report
    for reason in (None, "diverged", "pitch"):
        rep = {**last, "termination_reason": [reason, reason]}
        for start in (False, True):
            whole = full.driver.info(rep, 1, 1, start)
            assert whole["crashed"] == (reason == "pitch") and whole["diverged"] == (reason == "diverged")
            for key in INFO_KEYS:
                alone = full.driver.info(rep, 1, 1, start, frozenset({key}))
                assert list(alone) == [key] and _same(alone[key], whole[key]), (key, reason)
    pair = full.driver.info(rep, 0, 0, False, frozenset({"time_s", "reward_tracking"}))
    assert list(pair) == ["reward_tracking", "time_s"]  # (in the order of INFO_KEYS)
    with pytest.raises(
        InvalidConfigError, match=r"unknown `info_keys` \['colour'\]; allowed: reward_tracking"
    ):
        FlapMAVVecEnv(2, info_keys=["colour"])
    with pytest.raises(InvalidConfigError, match="iterable of info keys"):
        FlapMAVVecEnv(2, info_keys="state")


def test_make_vec_takes_disable_env_checker_in_every_mode() -> None:
    """`gymnasium.make_vec` hands `disable_env_checker` (which docs/envs.md suggests
    after a failed first reset) to the vector entry point as well: accepted there too,
    and both modes fly the same episodes."""
    out = []
    for mode in ("vector_entry_point", "sync"):
        v = gym.make_vec("FlapMAV-Hover-v0", num_envs=2, vectorization_mode=mode, disable_env_checker=True)
        obs, _ = v.reset(seed=4)
        out.append((obs, v.step(np.zeros((2, 6), np.float32))[0]))
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InvalidConfigError, match="unknown env argument `colour`"):
        flapmav_env.FlapMAVVectorEnv(2, colour=1)
