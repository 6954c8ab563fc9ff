"""The RL task's rules, number by number: reward terms, termination limits, action clipping,
the randomisation's draws and the task schedules (docs/envs.md). Each test pins a rule that a
plausible slip (a wrong angle, limit, draw or clip) would break."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flapmav_env  # noqa: F401  (registers the ids)
from flapmav_env import Randomization, VehicleParams, hover_limit_cycle
from flapmav_env.envs import TASKS, Driver

HOVER_CMD: list[tuple[float, list[float]]] = [(0.0, [0.0, 0.0, 0.0, 0.0])]


def _reason_after_one_step(
    task: str, offset: np.ndarray, schedule: list[tuple[float, list[float]]]
) -> str | None:
    d = Driver(1, task=task)
    x0 = hover_limit_cycle(VehicleParams()) + offset
    d.core.reset([0], [VehicleParams()], x0[None, :], [schedule])
    reason: str | None = d.step(np.zeros((1, 6), np.float32))["termination_reason"][0]
    return reason


def test_reward_terms_follow_the_documented_formulas() -> None:
    env = gym.make("FlapMAV-Hover-v0", randomize="default")  # theta, psi, heading errors != 0
    env.reset(seed=5)
    a = np.array([0.3, -0.2, 0.1, 0.0, -0.4, 0.5], np.float32)
    _, reward, _, _, info = env.step(a)
    s, r = info["state"], info["reference"]
    assert abs(s[4]) > 0 and abs(s[5]) > 0 and abs(s[3] - r[3]) > 0
    want = {
        "tracking": np.exp(-((np.linalg.norm(s[:3] - r[:3]) / 0.01) ** 2)),
        "heading": 0.2 * np.exp(-(((s[3] - r[3]) / 0.05) ** 2)),
        "attitude": -0.1 * (s[4] ** 2 + s[5] ** 2) / 0.1**2,
        "effort": -0.02 * float(np.mean(a.astype(np.float64) ** 2)),
        "smoothness": -0.02 * float(np.mean(a.astype(np.float64) ** 2)),  # previous action 0 after reset
        "crash": 0.0,
    }
    for name, value in want.items():
        assert info[f"reward_{name}"] == pytest.approx(value, rel=1e-12, abs=1e-300), name
    assert reward == pytest.approx(sum(want.values()), rel=1e-12)
    # The smoothness term compares with the previous step's action.
    _, _, _, _, info = env.step(a)
    assert info["reward_smoothness"] == 0.0
    b = np.full(6, 0.5, np.float32)
    _, _, _, _, info = env.step(b)
    assert info["reward_smoothness"] == pytest.approx(
        -0.02 * np.mean((b - a.astype(np.float64)) ** 2), rel=1e-12
    )


def test_actions_are_clipped_to_the_unit_box() -> None:
    # Direct control: the effort of a clipped action is that of +-1.
    env = gym.make("FlapMAV-Hover-v0", control="direct")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.full(6, 5.0, np.float32))
    assert info["reward_effort"] == pytest.approx(-0.02, abs=1e-15)
    # Residual control: 3 and 1 fly the same bits.
    runs = []
    for value in (3.0, 1.0):
        env = gym.make("FlapMAV-Hover-v0")
        env.reset(seed=1)
        obs, rew, _, _, info = env.step(np.full(6, value, np.float32))
        runs.append((obs, rew, info["inputs"]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    assert runs[0][1] == runs[1][1]


def test_termination_limits_of_each_task() -> None:
    off = np.zeros(12)
    off[0] = 0.6  # 0.6 m off the reference: beyond hover's 0.5 m, inside track's 1 m
    assert _reason_after_one_step("hover", off, HOVER_CMD) == "position_error"
    assert _reason_after_one_step("track", off, HOVER_CMD) is None
    # Tilt is |theta| or |psi| > 1 rad; phi is the heading, commanded, never a tilt.
    for k in (4, 5):
        off = np.zeros(12)
        off[k] = 1.05
        assert _reason_after_one_step("track", off, HOVER_CMD) == "tilt", k
    off = np.zeros(12)
    off[3] = 1.05
    assert _reason_after_one_step("track", off, [(0.0, [0.0, 0.0, 0.0, 1.05])]) is None


def _one_trim_step(task: str, offset: np.ndarray) -> tuple[str | None, np.ndarray, np.ndarray]:
    """(termination_reason, true state, reference) after one step of zero *direct* action:
    the trim inputs, so no saturated controller moves the probe; the reference rests at the
    origin. The limits are checked on the true state after each beat, whatever the control."""
    d = Driver(1, task=task, control="direct")
    x0 = hover_limit_cycle(VehicleParams()) + offset
    d.core.reset([0], [VehicleParams()], x0[None, :], [HOVER_CMD])
    rep = d.step(np.zeros((1, 6), np.float32))
    return rep["termination_reason"][0], rep["state"][0], rep["reference"][0]


@pytest.mark.parametrize(("task", "limit"), [("hover", 0.5), ("track", 1.0), ("mission", 1.0)])
def test_position_limit_on_both_sides(task: str, limit: float) -> None:
    """|p - p_ref| > 0.5 m (hover) / 1 m (track, mission) terminates; the norm, not each axis."""
    directions = [np.eye(3)[k] * sign for k in range(3) for sign in (1.0, -1.0)]
    directions.append(np.ones(3) / np.sqrt(3))  # each axis at 0.58 of the limit
    for direction in directions:
        for delta, want in ((-1e-3, None), (1e-3, "position_error")):
            off = np.zeros(12)
            off[:3] = direction * (limit + delta)
            reason, state, ref = _one_trim_step(task, off)
            err = float(np.linalg.norm(state[:3] - ref[:3]))
            # The probe is still on its side of the limit, within 2 mm, when checked.
            assert 0.0 < np.sign(delta) * (err - limit) < 2e-3, (direction, delta, err)
            assert reason == want, (task, direction, delta, err, reason)


def test_tilt_and_rate_limits_on_both_sides() -> None:
    """|theta| or |psi| > 1 rad is a tilt, |p|, |q| or |r| > 100 rad/s a rate, each sign."""
    for k in (4, 5):  # theta, psi
        for sign in (1.0, -1.0):
            for delta, want in ((-1e-3, None), (1e-3, "tilt")):
                off = np.zeros(12)
                off[k] = sign * (1.0 + delta)
                reason, state, _ = _one_trim_step("track", off)
                assert 0.0 < np.sign(delta) * (abs(state[k]) - 1.0) < 2e-3, (k, sign, delta, state[k])
                assert reason == want, (k, sign, delta, state[k], reason)
    for k in (9, 10, 11):  # p, q, r
        for sign in (1.0, -1.0):
            for delta, want in ((-1.0, None), (1.0, "rate")):
                off = np.zeros(12)
                off[k] = sign * (100.0 + delta)
                reason, state, _ = _one_trim_step("track", off)
                assert 0.0 < np.sign(delta) * (abs(state[k]) - 100.0) < 2.0, (k, sign, delta, state[k])
                assert np.abs(state[4:6]).max() < 0.9  # no tilt on the way (0.84 rad at most)
                assert reason == want, (k, sign, delta, state[k], reason)


def test_crash_and_divergence_flags_are_exclusive() -> None:
    d = Driver(2)
    for i in range(2):
        d.seed(i, i)
    d.reset([0, 1])
    rep = dict(d.step(np.zeros((2, 6), np.float32)))
    rep["termination_reason"] = ["diverged", "tilt"]
    for k, (crashed, diverged) in enumerate([(False, True), (True, False)]):
        info = d.info(rep, k, k, False)
        assert (info["crashed"], info["diverged"]) == (crashed, diverged)
    vinfo = d.vector_info(rep, np.zeros(2, bool))
    assert list(vinfo["crashed"]) == [False, True] and list(vinfo["diverged"]) == [True, False]


def test_randomization_draws_each_field_from_its_own_range() -> None:
    base = VehicleParams.nominal()
    rels = {"mass_rel": 0.3, "alpha_rel": 0.2, "cl_rel": 0.1, "cd_rel": 0.1, "inertia_rel": 0.5}
    p, _ = Randomization(**rels).sample(np.random.default_rng(7), base)
    r = np.random.default_rng(7)
    u = [float(r.uniform(-v, v)) for v in rels.values()]  # the documented draw order
    assert p.mass_kg == pytest.approx(base.mass_kg * (1 + u[0]), rel=1e-15)
    assert p.alpha_deg == pytest.approx(base.alpha_deg * (1 + u[1]), rel=1e-15)
    assert p.cl_scale == pytest.approx(1 + u[2], rel=1e-15)
    assert p.cd_scale == pytest.approx(1 + u[3], rel=1e-15)
    ratios = [
        getattr(p, f"inertia_{a}_kg_m2") / getattr(base, f"inertia_{a}_kg_m2") for a in ("xx", "yy", "zz")
    ]
    np.testing.assert_allclose(ratios, 1 + u[4], rtol=1e-15)  # one common factor
    # A range of zero draws nothing: only the named field moves.
    p, _ = Randomization(cd_rel=0.1).sample(np.random.default_rng(0), base)
    assert p.cl_scale == 1.0 and p.cd_scale != 1.0 and 0.9 <= p.cd_scale <= 1.1
    p, _ = Randomization(cl_rel=0.1).sample(np.random.default_rng(0), base)
    assert p.cd_scale == 1.0 and p.cl_scale != 1.0 and 0.9 <= p.cl_scale <= 1.1
    # Root offsets move both wings alike.
    p, _ = Randomization(root_dz_m=0.002, root_dx_m=0.001).sample(np.random.default_rng(0), base)
    assert p.root_dz_left_m == p.root_dz_right_m != 0.0 and abs(p.root_dz_right_m) <= 0.002
    assert p.root_dx_left_m == p.root_dx_right_m != base.root_dx_right_m
    # ... and are added to the base vehicle's own (nominal dx = -5 mm on both wings): with
    # every *_rel zero the draws are dx, then dz (the documented order).
    r = np.random.default_rng(0)
    dx, dz = float(r.uniform(-0.001, 0.001)), float(r.uniform(-0.002, 0.002))
    assert base.root_dx_right_m == base.root_dx_left_m == -0.005
    assert p.root_dx_right_m == pytest.approx(base.root_dx_right_m + dx, rel=1e-15)
    assert p.root_dx_left_m == pytest.approx(base.root_dx_left_m + dx, rel=1e-15)
    assert p.root_dz_right_m == pytest.approx(base.root_dz_right_m + dz, rel=1e-15)
    assert p.root_dz_left_m == pytest.approx(base.root_dz_left_m + dz, rel=1e-15)
    # An asymmetric base: each wing keeps its own base offset plus the common draw.
    skew = base.replace(
        root_dx_right_m=-0.004, root_dx_left_m=-0.006, root_dz_right_m=0.001, root_dz_left_m=-0.0015
    )
    q, _ = Randomization(root_dz_m=0.002, root_dx_m=0.001).sample(np.random.default_rng(0), skew)
    got = [q.root_dx_right_m, q.root_dx_left_m, q.root_dz_right_m, q.root_dz_left_m]
    np.testing.assert_allclose(got, [-0.004 + dx, -0.006 + dx, 0.001 + dz, -0.0015 + dz], rtol=1e-15)
    assert q.mass_kg == skew.mass_kg and q.inertia_yy_kg_m2 == skew.inertia_yy_kg_m2


def test_track_schedule_is_a_waypoint_every_8_s_after_a_1_s_hover() -> None:
    sched = TASKS["track"].schedule(np.random.default_rng(0), np.zeros(12))
    assert [t for t, _ in sched] == [0.0, 1.0, 9.0, 17.0]
    assert sched[0][1] == [0.0, 0.0, 0.0, 0.0]
    bound = np.array([0.15, 0.2, 0.2, 0.1])
    for _, wp in sched[1:]:
        assert np.all(np.abs(wp) <= bound) and np.any(np.abs(wp) > 0.5 * bound)
