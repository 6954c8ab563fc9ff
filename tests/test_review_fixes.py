"""Review findings on the SB3 adapter, LQIPolicy, the CLI, the mission runner's
saturation report and Fig. 7.8: each test failed (or could not run) before its fix."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import flapmav_env
from flapmav_env import VehicleParams, errors
from flapmav_env.cli import main
from flapmav_env.mission import fly_mission, fly_missions, summary
from flapmav_env.policies import LQIPolicy
from flapmav_env.sb3 import ConcatVecEnv, FlapMAVVecEnv


def test_sb3_metadata_is_a_fresh_copy_with_the_envs_frame_rate_and_no_render_modes() -> None:
    f_hz = VehicleParams.nominal().omega_star_hz()
    for beats in (1, 4):
        v = FlapMAVVecEnv(2, wingbeats_per_step=beats)
        md = v.get_attr("metadata")
        single = flapmav_env.FlapMAVEnv(wingbeats_per_step=beats).metadata["render_fps"]
        assert [m["render_fps"] for m in md] == [round(f_hz / beats)] * 2 == [single] * 2
        assert md[0]["render_modes"] == [] and md[0] is not md[1]
        md[0]["render_fps"] = 1  # a caller's edit changes neither the class nor later calls
        md[0]["render_modes"].append("human")
        assert v.get_attr("metadata", 0)[0]["render_fps"] == round(f_hz / beats)
        assert v.get_attr("metadata", 0)[0]["render_modes"] == []
    assert flapmav_env.FlapMAVEnv.metadata == {"render_modes": ["rgb_array"], "render_fps": 30}
    c = ConcatVecEnv([FlapMAVVecEnv(1), FlapMAVVecEnv(1, task="mission")])
    assert [m["render_modes"] for m in c.get_attr("metadata")] == [[], []]


def test_sb3_per_env_spaces_and_seeds_as_dummy_vec_env_reports_them() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    v = FlapMAVVecEnv(2)
    dummy = DummyVecEnv([lambda: gym.make("FlapMAV-Hover-v0", duration_s=0.02)] * 2)
    for name in ("observation_space", "action_space"):
        ours, theirs = v.get_attr(name), dummy.get_attr(name)
        assert ours == theirs == [getattr(v, name)] * 2
        assert ours[0] is not ours[1] and v.get_attr(name)[1] is ours[1]  # each env's own, kept
        assert v.has_attr(name)
    for venv in (v, dummy):
        venv.seed(5)
        venv.reset()
    assert v.get_attr("np_random_seed") == dummy.get_attr("np_random_seed") == [5, 6]
    assert v.get_attr("np_random_seed", [-1]) == [6]
    # A generator set directly has no known seed (-1), as for a Gymnasium env.
    v.set_attr("np_random", np.random.default_rng(0), indices=[1])
    assert v.get_attr("np_random_seed") == [5, -1]
    for name in ("np_random_seed", "observation_space"):
        with pytest.raises(errors.InvalidConfigError, match=f"`{name}`.*cannot be set"):
            v.set_attr(name, None)


def test_sb3_get_attr_does_not_hand_out_the_drivers_methods() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    v = FlapMAVVecEnv(2)
    dummy = DummyVecEnv([lambda: gym.make("FlapMAV-Hover-v0", duration_s=0.02)])
    assert not dummy.has_attr("seed")  # Gymnasium 1.x envs have no seed attribute
    with pytest.raises(AttributeError, match=r"no attribute `seed`.*VecEnv\.seed\(\)"):
        v.get_attr("seed")
    for name in ("seed", "reset", "step", "info", "no_such_thing"):
        assert not v.has_attr(name), name
    assert v.has_attr("task") and v.get_attr("control") == ["residual", "residual"]


def test_concat_vec_env_names_bad_parts_and_steps_all_or_nothing() -> None:
    with pytest.raises(errors.InvalidConfigError, match="`parts` must hold at least one FlapMAVVecEnv"):
        ConcatVecEnv([])
    with pytest.raises(errors.DTypeError, match=r"`parts\[0\]` must be a FlapMAVVecEnv, got int"):
        ConcatVecEnv([1])  # type: ignore[list-item]
    with pytest.raises(errors.DTypeError, match="`parts` must be a list of FlapMAVVecEnv, got FlapMAVVecEnv"):
        ConcatVecEnv(FlapMAVVecEnv(1))  # type: ignore[arg-type]
    one = FlapMAVVecEnv(1)
    with pytest.raises(errors.InvalidConfigError, match=r"`parts\[1\]` is `parts\[0\]` again"):
        ConcatVecEnv([one, one])
    first, second = FlapMAVVecEnv(1), FlapMAVVecEnv(1)
    c = ConcatVecEnv([first, second])
    for venv in (first, c):
        with pytest.raises(RuntimeError, match=r"no pending actions: call step_async\(actions\) first"):
            venv.step_wait()
    first.reset()  # the second part was never reset: no part takes the actions
    with pytest.raises(gym.error.ResetNeeded):
        c.step_async(np.zeros((2, 6), np.float32))
    assert first._actions is None


def test_lqi_policy_names_bad_envs_and_infos() -> None:
    with pytest.raises(errors.DTypeError, match="`env` must be a FlapMAV env, got NoneType"):
        LQIPolicy(None)
    with pytest.raises(errors.InvalidConfigError, match=r"`env` must have control='direct'.*'residual'"):
        LQIPolicy(gym.make("FlapMAV-Hover-v0"))
    env = gym.make("FlapMAV-Hover-v0", control="direct", duration_s=0.1)
    obs, info = env.reset(seed=0)
    policy = LQIPolicy(env)
    with pytest.raises(errors.InvalidInputError, match="`info` has no key 'episode_start'"):
        policy(obs, {})
    no_state = {k: v for k, v in info.items() if k != "measured_state"}
    with pytest.raises(errors.InvalidInputError, match="no key 'measured_state'"):
        policy(obs, no_state)
    short = {**info, "measured_state": info["measured_state"][:11]}
    with pytest.raises(
        errors.ShapeError,
        match=r"`info\['measured_state'\]` must have shape \(1, 12\) or \(12,\), got \(11,\)",
    ):
        policy(obs, short)
    with pytest.raises(errors.DTypeError, match=r"`info\['time_s'\]` must be numeric, got str"):
        policy(obs, {**info, "time_s": "soon"})
    with pytest.raises(errors.DTypeError, match="`info` must be the env's info dict"):
        policy(obs, None)  # type: ignore[arg-type]
    # The refused calls left the controller untouched: it acts as a fresh one does.
    assert np.array_equal(policy(obs, info), LQIPolicy(env)(obs, info))
    venv = FlapMAVVecEnv(2, control="direct", seed=0)
    vobs = venv.reset()
    vpolicy = LQIPolicy(venv)
    infos = [venv.reset_infos[0], {k: v for k, v in venv.reset_infos[1].items() if k != "command"}]
    with pytest.raises(errors.InvalidInputError, match=r"`info\[1\]` has no key 'command'"):
        vpolicy(vobs, infos)
    assert vpolicy(vobs, venv.reset_infos).shape == (2, 6)


WAYPOINTS = [[0.0, [0.0, 0.0, 0.0, 0.0]], [0.5, [0.05, 0.0, 0.0, 0.0]], [1.5, [0.05, 0.03, -0.02, 0.1]]]


def test_cli_mission_flies_a_schedule_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "waypoints.json"
    f.write_text(json.dumps(WAYPOINTS))
    argv = ["mission", "--schedule", str(f), "--duration", "3", "--fidelity", "averaged", "--case", "nominal"]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["nominal"]
    assert not out["lost"] and out["updates"] > 600 and out["flown_s"] == pytest.approx(3.0, abs=0.01)
    # Tracked: every axis within 5 % of the thesis's tracking envelope (Fig. 7.4).
    from flapmav_env.mission import THESIS_ENVELOPE

    for axis in ("x", "y", "z", "phi"):
        assert 0 < out["max_abs_error"][axis] < 0.05 * THESIS_ENVELOPE[axis], axis
    # The file's waypoints were flown (the same numbers as the Python call), not the
    # thesis table (which holds the origin for its first 5 s: no y or phi error at all).
    py = summary(fly_mission(schedule=WAYPOINTS, duration_s=3.0, fidelity="averaged", record=False))
    assert out == json.loads(json.dumps(py))
    thesis = fly_mission(duration_s=3.0, fidelity="averaged", record=False)
    assert thesis["max_abs_error"]["y"] == 0.0 and out["max_abs_error"]["y"] > 1e-7
    assert main(argv) == 0
    assert f"schedule {f}, 3 s" in capsys.readouterr().out


def test_cli_mission_names_a_malformed_schedule_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cases = {
        "{bad": "is not a readable JSON file",
        '{"t": 0}': "must hold a non-empty list of [time_s, [x_d, y_d, z_d, phi_d]] points, got a dict",
        "[]": "got an empty list",
        "[[0, [0, 0, 0, 0]], [1, [0, 0, 0]]]": (
            "point 1 must be [time_s, [x_d, y_d, z_d, phi_d]] (numbers), got [1, [0, 0, 0]]"
        ),
        '[[0, [0, 0, 0, 0]], [1, [0, "up", 0, 0]]]': "point 1 must be",
        "[[0, [0, 0, 0, 0]], [2, [0, 0, 0, 0]], [1, [0, 0, 0, 0]]]": "times must increase (point 2)",
        "[[1, [0, 0, 0, 0]]]": "the first at t = 0",
        "[[0, [0, 0, 0, 2.0]]]": "point 0: |phi_d| must be <= 1.5 rad",
    }
    for k, (text, msg) in enumerate(cases.items()):
        f = tmp_path / f"s{k}.json"
        f.write_text(text)
        with pytest.raises(SystemExit) as e:
            main(["mission", "--schedule", str(f), "--duration", "1", "--fidelity", "averaged"])
        err = capsys.readouterr().err
        assert e.value.code == 2 and f"--schedule {str(f)!r}" in err and msg in err, (text, err)
    with pytest.raises(SystemExit):
        main(["mission", "--help"])  # the format is documented
    assert "list of [time_s, [x_d, y_d, z_d, phi_d]] points" in " ".join(capsys.readouterr().out.split())


def test_refused_train_and_figures_options_leave_no_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    small = {"total_timesteps": 64, "num_envs": 2, "n_steps": 32, "batch_size": 32}
    cases = [
        ('{"reward": {"effort_weight": NaN}}', r"`reward['effort_weight']` must be a finite number, got nan"),
        ('{"reward": {"bogus_weight": 1.0}}', "bogus_weight"),  # refused by the env
        ('{"extra": {"bogus": 1}}', "`extra` key 'bogus' is not a free PPO argument"),
    ]
    for k, (text, msg) in enumerate(cases):
        cfg = tmp_path / f"c{k}.json"
        cfg.write_text(json.dumps(small)[:-1] + ", " + text[1:])
        out = tmp_path / f"run{k}"
        with pytest.raises(SystemExit) as e:
            main(["train", "--out", str(out), "--config", str(cfg), "--no-progress"])
        err = capsys.readouterr().err
        assert e.value.code == 2 and msg in err, (text, err)
        assert not out.exists(), text
    out = tmp_path / "figs"
    with pytest.raises(SystemExit) as e:
        main(["figures", "--duration", "-1", "--out", str(out)])
    assert e.value.code == 2 and "duration_s" in capsys.readouterr().err
    assert not out.exists()


def test_saturation_fraction_counts_the_clipped_updates() -> None:
    """A 30 cm step in x needs |u| up to 1.5e-3: a 1e-3 phase-rate limit clips some
    updates, the default 0.9 none."""
    step = [(0.0, [0.0, 0.0, 0.0, 0.0]), (0.2, [0.3, 0.0, 0.0, 0.0])]
    base = {"schedule": step, "duration_s": 3.0, "fidelity": "averaged"}
    free, tight = fly_missions([base, {**base, "phase_rate_max": 1e-3}])
    lf, lt = free["log"], tight["log"]
    assert free["saturation_fraction"] == 0.0 and not lf["saturated"].any()
    assert np.array_equal(lf["inputs"], lf["raw_inputs"])
    assert 1.4e-3 < np.abs(lf["inputs"][:, :2]).max() < 1.6e-3
    assert not tight["lost"] and tight["updates"] == len(lt["time_s"])
    assert 0.02 < tight["saturation_fraction"] < 0.5
    assert tight["saturation_fraction"] == pytest.approx(lt["saturated"].mean(), abs=1e-12)
    # Logged (applied) inputs never exceed the limit; the clipped updates are exactly
    # those whose raw inputs did.
    assert np.abs(lt["inputs"][:, :2]).max() <= 1e-3
    np.testing.assert_array_equal(lt["saturated"], (np.abs(lt["raw_inputs"][:, :2]) > 1e-3).any(axis=1))
    assert tight["input_max"][:2] == [1e-3, 1e-3]


def test_fig_7_8_shows_theta_and_q_within_the_wingbeats(tmp_path: Path) -> None:
    from flapmav_env.figures import SAMPLES_PER_BEAT, magnified_pitch, pitch_figure, pitch_within_beats

    opts = {"duration_s": 20.2}
    r = fly_mission(**opts)
    beats = pitch_within_beats(r, opts, 20.0, 0.1)
    assert isinstance(beats, dict), beats
    t, q = beats["time_s"], beats["q"]
    assert len(t) % SAMPLES_PER_BEAT == 0 and 45 <= len(t) // SAMPLES_PER_BEAT <= 49
    assert 19.9 <= t[0] < 19.905 and 20.095 < t[-1] <= 20.105 and (np.diff(t) > 0).all()
    # The replay is the flight: at every cycle start it matches the logged state.
    assert beats["max_error"][0] < 1e-8 and beats["max_error"][1] < 1e-5
    # q swings within each beat (thesis Fig. 7.8: about ±0.8 rad/s), which the
    # cycle-start samples of the log cannot show.
    assert 0.6 < q.max() < 1.0 and -1.0 < q.min() < -0.6
    log = r["log"]
    window = (log["time_s"] >= 19.9) & (log["time_s"] <= 20.1)
    assert np.ptp(log["state"][window, 10]) < 0.05
    fig = pitch_figure(log, "Fig. 7.8", 20.0, 0.1, beats)
    assert [a.get_ylabel() for a in fig.axes] == ["theta (rad)", "q (rad/s)"]
    np.testing.assert_array_equal(fig.axes[1].lines[0].get_ydata(), q)
    path = magnified_pitch(log, tmp_path / "fig7_08.png", "Fig. 7.8", 20.0, 0.1, beats)
    assert path.stat().st_size > 20_000
    # Without a left-wing cycle start in the log the wings' phase offset is unknown:
    # the figure falls back to the cycle starts and says why.
    right = {**opts, "timing": "right_wing"}
    reason = pitch_within_beats(fly_mission(**right), right, 20.0, 0.1)
    assert isinstance(reason, str) and "right_wing" in reason
