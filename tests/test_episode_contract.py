"""What the env's docstring promises beyond the Gymnasium checkers: where a step of
several wingbeats ends, what ``info["lqi_inputs"]`` is, rendering without side
effects, the vector env's seeds, and options refused before any work is done."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import flapmav_env
from flapmav_env import VehicleParams
from flapmav_env.envs import FlapMAVVectorEnv
from flapmav_env.errors import InvalidConfigError
from flapmav_env.policies import LQIPolicy

BEAT_S = 1.0 / VehicleParams.nominal().omega_star_hz()


def _fly_until_truncated(env: gym.Env, max_steps: int = 10_000) -> tuple[list[float], dict]:
    """Step times from the reset's (which has flown one trim wingbeat) to truncation."""
    _, info = env.reset(seed=0)
    times = [info["time_s"]]
    for _ in range(max_steps):
        _, _, terminated, truncated, info = env.step(np.zeros(6, np.float32))
        assert not terminated
        times.append(info["time_s"])
        if truncated:
            return times, info
    raise AssertionError("never truncated")


@pytest.mark.parametrize(("beats", "duration_s"), [(10, 0.1), (7, 0.05), (10_000, 0.2)])
def test_a_step_of_several_wingbeats_stops_at_the_episode_end(beats: int, duration_s: float) -> None:
    """Truncation comes at the first wingbeat end at or after the duration, not at
    the end of a step that would run past it (before session 23, 10 000 beats per
    step and a 1-s episode flew to 41.5 s)."""
    env = gym.make("FlapMAV-Hover-v0", wingbeats_per_step=beats, duration_s=duration_s)
    times, _ = _fly_until_truncated(env)
    # Trim hover: every beat lasts the nominal period (to the controller's ~1e-3).
    assert duration_s - 1e-9 <= times[-1] < duration_s + 1.01 * BEAT_S
    assert times[-2] < duration_s
    # All steps but the last fly the full number of beats.
    full = np.diff(times[:-1]) / BEAT_S
    np.testing.assert_allclose(full, beats, rtol=2e-3)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(6, np.float32))


def test_the_vector_env_truncates_at_the_same_wingbeat() -> None:
    venv = FlapMAVVectorEnv(3, wingbeats_per_step=10, duration_s=0.1)
    venv.reset(seed=0)
    single = gym.make("FlapMAV-Hover-v0", wingbeats_per_step=10, duration_s=0.1)
    single.reset(seed=0)
    for _ in range(5):
        _, _, term, trunc, info = venv.step(np.zeros((3, 6), np.float32))
        _, _, sterm, strunc, sinfo = single.step(np.zeros(6, np.float32))
        assert info["time_s"][0] == sinfo["time_s"] and trunc[0] == strunc and term[0] == sterm
        if strunc:
            break
    assert strunc and sinfo["time_s"] < 0.1 + 1.01 * BEAT_S


def test_lqi_inputs_are_the_next_steps_base() -> None:
    """With a zero residual, the inputs applied in step n + 1 are exactly step n's
    ``lqi_inputs`` (the base computed at step n's end), as the docstring says."""
    env = gym.make("FlapMAV-Hover-v0")
    _, info = env.reset(seed=3)
    base = info["lqi_inputs"]
    for _ in range(30):
        _, _, terminated, _, info = env.step(np.zeros(6, np.float32))
        assert not terminated and not info["saturated"]
        assert np.array_equal(info["inputs"], base)
        base = info["lqi_inputs"]


def test_lqi_policy_warns_when_it_holds_inputs_over_several_wingbeats() -> None:
    with pytest.warns(UserWarning, match="wingbeats_per_step=5"):
        LQIPolicy(gym.make("FlapMAV-Hover-v0", control="direct", wingbeats_per_step=5))
    with pytest.warns(UserWarning, match="timing='per_wing'"):
        LQIPolicy(gym.make("FlapMAV-Hover-v0", control="direct", timing="per_wing"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        LQIPolicy(gym.make("FlapMAV-Hover-v0", control="direct"))


def test_render_fps_is_real_time() -> None:
    """One frame per step: the nominal wingbeat rate over the beats per step."""
    f_hz = VehicleParams.nominal().omega_star_hz()
    assert 240.0 < f_hz < 242.5
    env = gym.make("FlapMAV-Hover-v0", render_mode="rgb_array")
    assert env.metadata["render_fps"] == round(f_hz)
    env4 = gym.make("FlapMAV-Hover-v0", render_mode="rgb_array", wingbeats_per_step=4)
    assert env4.metadata["render_fps"] == round(f_hz / 4)
    # Per instance: the class's metadata and the first env's are untouched.
    assert env.metadata["render_fps"] == round(f_hz)
    assert flapmav_env.FlapMAVEnv.metadata["render_fps"] == 30


def test_rendering_leaves_the_users_matplotlib_backend_alone(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """render(), plot_episode and the thesis figures draw outside pyplot: a user's
    backend (here svg) and pyplot's figure list are unchanged afterwards."""
    code = f"""
import matplotlib, numpy as np, gymnasium as gym, flapmav_env
from pathlib import Path
from flapmav_env.render import plot_episode
from flapmav_env.figures import magnified_pitch
env = gym.make("FlapMAV-Hover-v0", render_mode="rgb_array")
env.reset(seed=0)
_, _, _, _, info = env.step(np.zeros(6, np.float32))
frame = env.render()
assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8 and frame.std() > 0
plot_episode([info, info], {str(tmp_path / "ep.png")!r})
log = {{"time_s": np.linspace(19.9, 20.1, 50), "state": np.zeros((50, 12))}}
magnified_pitch(log, Path({str(tmp_path / "pitch.png")!r}), "t")
import matplotlib.pyplot as plt
print(matplotlib.get_backend(), len(plt.get_fignums()))
"""
    env = {**os.environ, "MPLBACKEND": "svg"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["svg", "0"]
    assert (tmp_path / "ep.png").stat().st_size > 1000 and (tmp_path / "pitch.png").stat().st_size > 1000


def test_vector_env_seeds_are_reported_as_sync_vector_env_reports_them() -> None:
    ours = FlapMAVVectorEnv(2, duration_s=0.02)
    sync = gym.make_vec("FlapMAV-Hover-v0", num_envs=2, vectorization_mode="sync", duration_s=0.02)
    for seed in (5, [7, None], None, [None, 11]):
        ours.reset(seed=seed)
        sync.reset(seed=seed)
        assert ours.np_random_seed == sync.np_random_seed
    assert ours.np_random_seed == (7, 11)
    fresh = FlapMAVVectorEnv(2, duration_s=0.02)
    fresh.reset()
    assert all(isinstance(s, int) and s >= 0 for s in fresh.np_random_seed)


def test_train_refuses_an_unknown_algorithm_argument_before_the_run_directory(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from train.run import TrainConfig, train

    for extra, match in (({"bogus": 1}, "'bogus' is not a free PPO argument"), ({"gamma": 0.9}, "'gamma'")):
        cfg = TrainConfig(total_timesteps=64, num_envs=2, n_steps=32, batch_size=32, extra=extra)
        with pytest.raises(InvalidConfigError, match=match) as e:
            train(cfg, tmp_path / "run", progress=False)
        assert "use_sde" in str(e.value)  # the allowed names are listed
        assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("timing", ["right_wing", "per_wing"])
def test_the_envs_lqi_base_flies_the_mission_runner_bit_for_bit(timing: str) -> None:
    """The Mission env with a zero residual is `flapmav mission`'s flight (same timing,
    gentle prefilters, lag-compensated measurement): its state at every step end equals
    the mission runner's at the same controller update, bit for bit, through the heading
    change (5 s) and the climb (20 s). With per-wing timing the runner also updates at
    the left wing's cycle starts, which the env does inside its steps."""
    from flapmav_env.mission import fly_mission

    duration = 25.0
    log = fly_mission(duration_s=duration, timing=timing)["log"]
    by_time = {float(t): s for t, s in zip(log["time_s"], log["state"], strict=True)}
    env = gym.make("FlapMAV-Mission-v0", timing=timing, duration_s=duration)
    env.reset(seed=0)
    matched = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(6, np.float32))
        if info["time_s"] in by_time:
            assert np.array_equal(info["state"], by_time[info["time_s"]]), info["time_s"]
            matched += 1
        if terminated or truncated:
            break
    steps = round(duration * VehicleParams.nominal().omega_star_hz())
    assert matched >= steps - 2
    # The runner's first update is at the end of the env's reset (its trim wingbeat); with
    # per-wing timing the others are the left wing's, inside the env's steps.
    extra = len(log["time_s"]) - matched
    assert (extra == 1) if timing == "right_wing" else (extra > 1000)


def test_training_and_evaluation_carry_the_env_timing(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """`TrainConfig.timing` is checked and reaches the training envs and every validation
    flight; a learned policy flies the timing it was trained with (old runs: right_wing)."""
    import baselines.evaluate as ev
    from train.run import TrainConfig

    with pytest.raises(InvalidConfigError, match="`timing` must be 'right_wing' or 'per_wing'"):
        TrainConfig(timing="both")
    assert TrainConfig.from_dict({}).timing == "right_wing"
    seen: list[str] = []

    class Spy(FlapMAVVectorEnv):
        def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
            seen.append(kwargs.get("timing", "right_wing"))
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(ev, "FlapMAVVectorEnv", Spy)

    class Zero:  # the attributes run_scenarios reads of a learned policy
        control, residual_scale, timing, path = "residual", None, "per_wing", Path("zero")

        def act(self, obs: np.ndarray) -> np.ndarray:
            return np.zeros((len(obs), 6), np.float32)

    ev.run_scenarios(Zero(), "hover", 0, 1, duration_s=0.01)  # type: ignore[arg-type]
    ev.run_scenarios("lqi", "hover", 0, 1, duration_s=0.01)
    ev.run_scenarios("lqi", "hover", 0, 1, duration_s=0.01, timing="per_wing")
    assert seen == ["per_wing", "right_wing", "per_wing"]
    # Old runs' config.json has no timing: their policies fly right_wing.
    import dataclasses

    default = {f.name: f.default for f in dataclasses.fields(ev.LearnedPolicy)}["timing"]
    assert default == "right_wing"


def test_per_wing_inputs_report_what_each_wing_flew() -> None:
    """With per-wing timing the left wing takes the update inside the beat; the right wing
    flies the inputs set at the beat start, which are the previous step's ``lqi_inputs``
    with a zero residual (bit for bit), and ``inputs`` reports those for it."""
    env = gym.make("FlapMAV-Mission-v0", timing="per_wing", duration_s=8.0)
    _, info = env.reset(seed=0)
    base, left_moved = info["lqi_inputs"], 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(6, np.float32))
        assert np.array_equal(info["inputs"][[0, 2, 4]], base[[0, 2, 4]]), info["time_s"]
        left_moved += not np.array_equal(info["inputs"][[1, 3, 5]], base[[1, 3, 5]])
        base = info["lqi_inputs"]
        if terminated or truncated:
            break
    assert not terminated and left_moved > 500  # the wings' cycles drift apart after the turn


def _heading_under_null_input(
    timing: str, measurement: str, null_input: float, fidelity: str = "blade_element"
) -> tuple[float, float, float]:
    """2 s of nominal hover with the constant residual a = [0, 0, 0, 0, null_input, 0]
    (G2's first column: the right wing's phase rate up, its amplitudes down, no change of
    the cycle-averaged loads): (min φ, max φ) in rad and the mean sampled p over the
    second second (rad/s)."""
    env = FlapMAVVectorEnv(
        1, task="hover", randomize=None, timing=timing, measurement=measurement, fidelity=fidelity
    )
    env.reset(seed=1)
    a = np.zeros((1, 6), np.float32)
    a[0, 4] = null_input
    phi, p = [], []
    for _ in range(480):
        _, _, term, _, info = env.step(a)
        assert not term[0]
        phi.append(info["state"][0, 3])
        p.append(info["state"][0, 9])
    return min(phi), max(phi), float(np.mean(p[240:]))


def test_per_wing_heading_swings_with_a_wing_phase_offset() -> None:
    """docs/envs.md, session 29: a null-space residual that only drifts the wings out of
    phase leaves the right-wing-timed heading within ~10 mrad but swings the per-wing-timed
    one by ~±100 mrad (less with the beat-mean measurement; not at all on the averaged model),
    the base behaviour behind the per-wing residuals' lost heading. Zero residual: both hold
    it within 2 mrad."""
    for timing in ("right_wing", "per_wing"):
        lo, hi, p = _heading_under_null_input(timing, "lag_compensated", 0.0)
        assert -2e-3 < lo and hi < 2e-3 and abs(p) < 0.1, (timing, lo, hi, p)
    lo, hi, p = _heading_under_null_input("right_wing", "lag_compensated", 0.2)
    assert -1e-3 < lo and 8e-3 < hi < 12e-3, (lo, hi)
    assert -10.5 < p < -9.5  # the within-beat yaw oscillation, no longer cancelled, sampled
    lo, hi, _ = _heading_under_null_input("per_wing", "lag_compensated", 0.2)
    assert -0.125 < lo < -0.110 and 0.045 < hi < 0.052, (lo, hi)
    lo, hi, _ = _heading_under_null_input("per_wing", "beat_mean", 0.2)
    assert -0.025 < lo < -0.018 and 0.014 < hi < 0.019, (lo, hi)
    # Without within-beat loads (averaged model) the phase offset does nothing.
    for timing in ("right_wing", "per_wing"):
        lo, hi, _ = _heading_under_null_input(timing, "lag_compensated", 0.2, "averaged")
        assert -1e-3 < lo and hi < 1e-3, (timing, lo, hi)


def test_per_wing_vector_env_equals_single_envs_in_lockstep_groups() -> None:
    """9 envs (two parallel tasks of 5 and 4 envs, each a lockstep group) with per-wing timing and random
    actions: each row equals a single env seeded s + i, bit for bit."""
    n, steps = 9, 40
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (steps, n, 6)).astype(np.float32)
    venv = FlapMAVVectorEnv(n, task="track", timing="per_wing", randomize="default", wingbeats_per_step=2)
    obs_v, _ = venv.reset(seed=40)
    rows = [venv.step(a) for a in actions]
    for i in range(n):
        env = gym.make("FlapMAV-Track-v0", timing="per_wing", randomize="default", wingbeats_per_step=2)
        obs, _ = env.reset(seed=40 + i)
        assert np.array_equal(obs, obs_v[i])
        for k in range(steps):
            obs, r, term, trunc, info = env.step(actions[k, i])
            o_v, r_v, term_v, _, info_v = rows[k]
            assert np.array_equal(obs, o_v[i]) and r == r_v[i], (i, k)
            assert np.array_equal(info["state"], info_v["state"][i]) and term == term_v[i]
            if term or trunc:
                break


def test_the_wrapped_native_functions_pickle() -> None:
    import pickle

    import flapmav_env as fe

    for f in (fe.cycle_average, fe.lqi_gains, fe.climb_stability):
        assert pickle.loads(pickle.dumps(f)) is f


def test_extra_may_set_what_the_script_leaves_free_for_that_algorithm() -> None:
    from stable_baselines3 import PPO, SAC

    from train.run import TrainConfig, _check_extra

    _check_extra(TrainConfig(algo="sac", extra={"ent_coef": "auto_0.1"}), SAC)  # set only for PPO
    with pytest.raises(InvalidConfigError, match="'ent_coef' is not a free PPO argument"):
        _check_extra(TrainConfig(extra={"ent_coef": 0.1}), PPO)


def test_resume_refuses_a_timing_an_older_run_did_not_have(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A run's config.json from before `timing` existed flew right_wing: resuming it with
    per_wing would relabel a right-wing policy."""
    import json

    from train.run import TrainConfig, _check_run_dir

    old = TrainConfig(normalize_obs=False, normalize_reward=False).to_dict()
    del old["timing"]
    (tmp_path / "config.json").write_text(json.dumps(old))
    ckpt = tmp_path / "checkpoints" / "step_1.zip"
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"")
    same = TrainConfig(normalize_obs=False, normalize_reward=False)
    _check_run_dir(same, tmp_path, ckpt)  # right_wing, as the old run
    per_wing = TrainConfig(normalize_obs=False, normalize_reward=False, timing="per_wing")
    with pytest.raises(InvalidConfigError, match="timing: 'right_wing' -> 'per_wing'"):
        _check_run_dir(per_wing, tmp_path, ckpt)


def test_crash_step_rewards_are_bounded_and_a_pitch_through_the_singularity_is_diverged() -> None:
    """Random residuals on randomised vehicles: every crash step's reward is at least
    the docstring's −30.1 (the pitch and yaw terms count up to the tilt limit). A
    review found −4e9 there: a pitch driven through θ = π/2 within one wingbeat
    left Euler angles of hundreds of radians, reported as a plain tilt."""
    env = FlapMAVVectorEnv(64, task="hover", randomize="default")
    env.reset(seed=164)
    rng = np.random.default_rng(164)
    worst, crashes = 0.0, 0
    for _ in range(60):
        a = np.clip(rng.normal(0.0, 1.0, (64, 6)), -1, 1).astype(np.float32)
        _, r, term, _, info = env.step(a)
        worst = min(worst, float(r.min()))
        crashes += int(term.sum())
        # (No pitch of these tumbles ends past θ = π/2: a pure pitch-over could.)
        assert np.abs(info["state"][:, 4]).max() < np.pi / 2
    assert crashes >= 20, crashes
    assert worst >= -30.1, worst
    env.close()
    # The reviewer's episode: seed 164, default randomisation, N(0, 1) actions.
    single = gym.make("FlapMAV-Hover-v0", randomize="default")
    single.reset(seed=164)
    rng = np.random.default_rng(164)
    for _ in range(27):
        _, r, term, _, info = single.step(np.clip(rng.normal(0, 1, 6), -1, 1).astype(np.float32))
        if term:
            break
    assert term and info["diverged"] and info["termination_reason"] == "diverged", info["termination_reason"]
    assert -30.1 <= r < -9.0 and abs(info["state"][4]) < np.pi / 2


def test_design_true_designs_the_controller_on_each_drawn_vehicle() -> None:
    """`Randomization(design="true")` was accepted and ignored (the controller was
    designed on the nominal vehicle): its carrier is now the drawn vehicle's ω*."""
    from flapmav_env import Randomization

    heavy = Randomization(mass_scale=1.3, design="true")
    nominal_design = Randomization(mass_scale=1.3, design="nominal")
    env_true = gym.make("FlapMAV-Hover-v0", randomize=heavy)
    env_nom = gym.make("FlapMAV-Hover-v0", randomize=nominal_design)
    _, i_true = env_true.reset(seed=3)
    _, i_nom = env_nom.reset(seed=3)
    drawn = VehicleParams(**i_true["draw"]["params"])
    core_true = env_true.unwrapped.driver.core
    assert core_true.carrier_rad_s == pytest.approx(drawn.omega_star_rad_s(), rel=1e-12)
    assert env_nom.unwrapped.driver.core.carrier_rad_s == pytest.approx(
        VehicleParams.nominal().omega_star_rad_s(), rel=1e-12
    )
    assert drawn.omega_star_rad_s() / VehicleParams.nominal().omega_star_rad_s() > 1.1
    # Designed on the true vehicle, the base holds hover at its own trim (phase
    # rates near 0); the nominal design's integrators make up the missing lift.
    for _ in range(200):
        _, _, t1, _, i_true = env_true.step(np.zeros(6, np.float32))
        _, _, t2, _, i_nom = env_nom.step(np.zeros(6, np.float32))
    assert not (t1 or t2)
    assert abs(i_true["lqi_inputs"][0]) < 0.01
    assert i_nom["lqi_inputs"][0] > 0.03, i_nom["lqi_inputs"]
    # LQIPolicy designs its bank once, so it refuses to stand in for this env's base.
    direct = gym.make("FlapMAV-Hover-v0", control="direct", randomize=heavy)
    with pytest.raises(InvalidConfigError, match="design='true'"):
        LQIPolicy(direct)
