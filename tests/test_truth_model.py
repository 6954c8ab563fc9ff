"""The truth model through the Python API: reference vectors, thesis numbers,
determinism, GIL release."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import pytest

from flapmav_env import Batch, VehicleParams, cycle_average, errors, hover_limit_cycle, wing_loads


def test_thesis_constants(vectors: dict[str, Any]) -> None:
    p = VehicleParams.nominal()
    q = VehicleParams.perturbed()
    # Eq. 3.1/5.8 against the thesis's printed trim frequencies: both 1.05e-5 below them,
    # the same ratio (rounding elsewhere in the thesis, docs/model-notes.md).
    for ours, printed in ((p.omega_star_hz(), 240.9937), (q.omega_star_hz(), 207.4485)):
        assert ours / printed - 1 == pytest.approx(-1.05e-5, abs=1e-6)
    # ... and against the reference implementation's, to its 1e-12.
    c = vectors["constants"]
    for ours, key in (
        (p.omega_star_hz(), "omega_star_hz_nominal"),
        (p.omega_star_rad_s(), "omega_star_rad_s_nominal"),
        (q.omega_star_hz(), "omega_star_hz_perturbed"),
        (q.omega_star_rad_s(), "omega_star_rad_s_perturbed"),
    ):
        assert ours == pytest.approx(c[key], rel=1e-12)
    inertia = (p.inertia_xx_kg_m2, p.inertia_yy_kg_m2, p.inertia_zz_kg_m2)
    np.testing.assert_allclose(inertia, np.diag(c["J"]), rtol=1e-12)
    assert np.count_nonzero(np.array(c["J"]) - np.diag(np.diag(c["J"]))) == 0  # principal axes
    # Table 7.1 planform: I_A = 1395 mm^4; centres of pressure from the planform integrals.
    assert p.area_moment_m4() == pytest.approx(1395e-12, rel=1e-12)
    assert p.y_cp_m() == pytest.approx(9.0581e-3, abs=5e-8)
    assert p.x_cp_m() == pytest.approx(-0.9806e-3, abs=5e-8)
    assert p.lift_coefficient() == pytest.approx(1.804561, abs=1e-6)
    assert p.drag_coefficient() == pytest.approx(1.703746, abs=1e-6)


def test_wing_loads_match_reference(vectors: dict[str, Any]) -> None:
    for case in vectors["wing_loads"]:
        i = case["inputs"]
        p = VehicleParams(patch_width_rad=i["eps"])
        wing = "right" if i["wing"] == "R" else "left"
        loads, mu, mu_dot, seg = wing_loads(p, wing, i["lambda"], i["a1"], i["a2"], i["u"], i["omega"])
        out = case["outputs"]
        assert seg == case["segment"]
        assert mu == pytest.approx(out["mu"], rel=1e-12)
        assert mu_dot == pytest.approx(out["mu_dot"], rel=1e-12)
        f, m = np.array(out["force_body"]), np.array(out["moment_body"])
        np.testing.assert_allclose(loads[:3], f, rtol=0, atol=1e-12 * np.abs(f).max())
        np.testing.assert_allclose(loads[3:], m, rtol=0, atol=1e-12 * np.abs(m).max())


def test_cycle_averages_match_reference(vectors: dict[str, Any]) -> None:
    for case in vectors["cycle_average"]:
        i = case["inputs"]
        p = VehicleParams(patch_width_rad=i["eps"])
        wing = "right" if i["wing"] == "R" else "left"
        got = cycle_average(p, wing, i["a1"], i["a2"], i["u"], i["omega"])
        f, m = np.array(case["outputs"]["force"]), np.array(case["outputs"]["moment"])
        np.testing.assert_allclose(got[:3], f, rtol=0, atol=1e-10 * np.abs(f).max())
        np.testing.assert_allclose(got[3:], m, rtol=0, atol=1e-10 * np.abs(m).max())


def test_hover_limit_cycle_matches_reference(vectors: dict[str, Any]) -> None:
    for case in vectors["hover_limit_cycle"]["cases"]:
        p = VehicleParams(patch_width_rad=case["eps"])
        got = hover_limit_cycle(p, case["omega0"])
        scale = np.array(case["amplitude_scale"])
        assert np.all(np.abs(got - np.array(case["state"])) <= 1e-10 * scale)
        assert got[[1, 3, 5, 7, 9, 11]].tolist() == [0.0] * 6


@pytest.mark.parametrize("index", [0, 1])
def test_open_loop_trajectory_matches_reference(vectors: dict[str, Any], index: int) -> None:
    case = vectors["trajectories"][index]
    p = VehicleParams(patch_width_rad=case["eps"])
    b = Batch(p, initial_state=np.array(case["x0"]), steps_per_beat=256)
    b.set_carriers(np.array([case["omega0"]]))
    scale = np.array(case["state_scale"])
    for u, want in zip(case["inputs"], case["states_after_each_beat"], strict=True):
        b.set_inputs(np.array([u]))
        b.step(1)
        assert np.all(np.abs(b.states[0] - np.array(want)) <= 1e-8 * scale)
    np.testing.assert_allclose(b.time_s[0], case["times"][-1], rtol=1e-14)


def test_async_trajectory_matches_reference(vectors: dict[str, Any]) -> None:
    case = vectors["async_trajectory"][0]
    p = VehicleParams(patch_width_rad=case["eps"])
    b = Batch(p, initial_state=np.array(case["x0"]), steps_per_beat=256)
    b.set_carriers(np.array([case["omega0"]]))
    b.set_inputs(np.array([case["inputs"]]))
    scale = np.array(case["state_scale"])
    t_prev = 0.0
    for t, want, phase in zip(case["times"], case["states"], case["wing_phase_at_times"], strict=True):
        b.advance(t - t_prev)
        t_prev = t
        assert np.all(np.abs(b.states[0] - np.array(want)) <= 1e-8 * scale)
        np.testing.assert_allclose(b.wing_phases_rad[0], phase, atol=1e-9)


def test_hover_trim_balances_weight() -> None:
    p = VehicleParams(patch_width_rad=0.0)
    w = p.omega_star_rad_s()
    r = cycle_average(p, "right", 0.5, 0.5, 0.0, w)
    left = cycle_average(p, "left", 0.5, 0.5, 0.0, w)
    # ω* is defined by this balance (Eq. 5.8), so it holds to round-off (measured 4.4e-16).
    assert r[0] + left[0] == pytest.approx(p.weight_n(), rel=1e-13)
    assert abs(r[1]) < 1e-12 * r[0]
    # At a1 = a2 and ε = 0 the strokes are symmetric: no Fz, pitching, rolling or net yawing.
    assert abs(r[2] + left[2]) < 1e-12 * r[0]
    assert abs(r[3] + left[3]) < 1e-12 * abs(r[5])
    assert abs(r[4] + left[4]) < 1e-12 * abs(r[5])
    assert abs(r[5] + left[5]) < 1e-12 * abs(r[5])


def test_open_loop_hover_from_rest_drifts_but_does_not_tumble() -> None:
    """model-notes says open-loop hover from rest "tumbles within ~1 s (q builds a mean of
    ~1 rad/s)". Measured: the start at rest lacks the limit cycle's q(0) = -0.2316 rad/s,
    and that missing offset becomes a mean pitch rate of +0.2316 rad/s (ε = 0, exactly
    -q_lc(0) to 1e-6; 0.26 rad/s at ε = 0.1, whose patches add a small mean pitching
    moment). So θ grows by ~0.23 rad/s and the tilted lift pushes the vehicle sideways
    (z = -0.38 m after 1 s): a drift, not a tumble; the pitch reaches 0.69 / 0.84 rad
    only after 3 s (docs/model.md, "Hover limit cycle")."""
    for eps, mean_q, theta_3s in [(0.0, 0.2316, 0.695), (0.1, 0.2647, 0.845)]:
        p = VehicleParams(patch_width_rad=eps)
        q_lc0 = hover_limit_cycle(p)[10]
        assert q_lc0 == pytest.approx(-0.2316, abs=1e-4)
        b = Batch(p, initial_state=np.zeros(12))
        b.set_inputs(np.array([[0.0, 0.0, 0.5, 0.5, 0.5, 0.5]]))
        b.advance(1.0)
        q_mean = b.last_beat_mean[0, 10]
        assert q_mean == pytest.approx(mean_q, abs=5e-4), eps
        if eps == 0.0:
            assert q_mean == pytest.approx(-q_lc0, rel=1e-6)
        x = b.states[0]
        assert x[4] == pytest.approx(q_mean, rel=0.1)  # θ(1 s) ≈ the mean rate × 1 s
        assert -0.40 < x[2] < -0.36 and np.abs(x[9:]).max() < 0.1
        b.advance(2.0)
        assert b.states[0, 4] == pytest.approx(theta_3s, abs=0.01)  # < 1 rad after 3 s


def _mixed_draws(n: int) -> tuple[list[VehicleParams], np.ndarray]:
    """Parameters and inputs of `_mixed`'s vehicles (the same draws, independently)."""
    rng = np.random.default_rng(3)
    params = [
        VehicleParams(
            mass_kg=9e-5 * (1 + 0.3 * rng.uniform(-1, 1)), alpha_deg=45 * (1 + 0.2 * rng.uniform(-1, 1))
        )
        for _ in range(n)
    ]
    inputs = np.column_stack([rng.uniform(-0.05, 0.05, (n, 2)), rng.uniform(0.4, 0.6, (n, 4))])
    return params, inputs


def _mixed(n: int, threads: int | None) -> Batch:
    params, inputs = _mixed_draws(n)
    b = Batch(params, num_threads=threads)
    b.set_inputs(inputs)
    return b


def test_bit_identical_across_threads_and_batch_position() -> None:
    outs = []
    for threads in (1, 2, 4):
        b = _mixed(200, threads)
        b.step(5)
        outs.append(b.states)
    assert np.array_equal(outs[0], outs[1]) and np.array_equal(outs[0], outs[2])
    # One vehicle alone equals the same vehicle inside the batch (its parameters and
    # inputs taken from the draws, not read back from the batch under test).
    big = _mixed(200, 2)
    params, inputs = _mixed_draws(200)
    np.testing.assert_array_equal(big.inputs, inputs)
    k = 123
    alone = Batch([params[k]], num_threads=1)
    alone.set_inputs(inputs[k : k + 1].copy())
    big.step(5)
    alone.step(5)
    assert np.array_equal(alone.states[0], big.states[k])


def test_recording_samples_the_cycle() -> None:
    p = VehicleParams.nominal()
    x0 = hover_limit_cycle(p)
    rec = Batch(p, initial_state=x0)
    plain = Batch(p, initial_state=x0)
    times, states = rec.step_recorded(2, samples_per_beat=16)
    plain.step(2)
    assert times.shape == (1, 32) and states.shape == (1, 32, 12)
    period = 2 * np.pi / p.omega_star_rad_s()
    np.testing.assert_allclose(np.diff(times[0]), period / 16, rtol=1e-9)
    # Recording interpolates inside steps: the trajectory is bit-identical.
    assert np.array_equal(states[0, -1], plain.states[0])
    assert np.array_equal(rec.states, plain.states)
    # Interpolated samples agree with a vehicle stopped exactly there (to the
    # accuracy of cubic Hermite interpolation inside a step of the default split,
    # at most 1/20 of a beat).
    scale = np.abs(states[0]).max(axis=0) + 1e-30
    for k in range(32):
        probe = Batch(p, initial_state=x0)
        probe.advance(float(times[0, k]))
        assert np.all(np.abs(states[0, k] - probe.states[0]) <= 1e-6 * scale), k  # measured ≤ 2.3e-7


def test_a_long_recording_in_pieces_is_consecutive_recordings() -> None:
    """A recording longer than one piece (~1e7 vehicle-steps: 76 beats for 2 vehicles at
    65 536 steps per beat) gives the samples and end states of two recordings of half its
    length, also when it starts mid-cycle (its first piece then has fewer samples, and the
    row's empty slots trail)."""
    p = VehicleParams.nominal()
    a, b = (Batch(p, num_vehicles=2, integrator="rk4", steps_per_beat=65536) for _ in range(2))
    for x in (a, b):
        x.set_inputs(np.array([[0.01, -0.01, 0.52, 0.5, 0.48, 0.5], [0.0, 0.0, 0.5, 0.5, 0.5, 0.5]]))
        x.advance(0.003)  # 0.72 of a beat
    times, states = a.step_recorded(200, 3)  # pieces of 76 + 76 + 48 beats
    halves = [b.step_recorded(100, 3) for _ in range(2)]  # 76 + 24 beats each
    assert np.array_equal(a.states, b.states)
    for i in range(2):
        taken = ~np.isnan(times[i])
        assert taken.sum() == 600 - 2 and not taken[-2:].any()  # (2 of 3 phases passed)
        both = [h[0][i] for h in halves], [h[1][i] for h in halves]
        t_h, x_h = np.concatenate(both[0]), np.concatenate(both[1])
        np.testing.assert_array_equal(times[i, taken], t_h[~np.isnan(t_h)])
        np.testing.assert_array_equal(states[i, taken], x_h[~np.isnan(t_h)])


def test_gil_is_released_while_stepping() -> None:
    # If the step held the GIL, no Python bytecode could run in another thread between the
    # worker's entry into the native call and its return, so no timestamp taken by this thread
    # could fall in the middle half of that interval. With the GIL released, the OS schedules
    # this thread many times in ~0.1 s even on a loaded 2-core machine; counting ticks in a
    # short window instead (as before) was flaky there.
    b = Batch(VehicleParams.nominal(), num_vehicles=64, num_threads=1)
    span: list[float] = []
    entered = threading.Event()

    failure: list[BaseException] = []

    def work() -> None:
        entered.set()
        t0 = time.perf_counter()
        try:
            b.step(400)
        except BaseException as e:  # re-raised below, in the test's thread
            failure.append(e)
        span.extend([t0, time.perf_counter()])

    t = threading.Thread(target=work)
    t.start()
    entered.wait()
    stamps = []
    while t.is_alive():
        stamps.append(time.perf_counter())
        time.sleep(0.0002)
    t.join()
    if failure:
        raise failure[0]
    t0, t1 = span
    lo, hi = t0 + 0.25 * (t1 - t0), t1 - 0.25 * (t1 - t0)
    inside = sum(lo < s < hi for s in stamps)
    assert inside >= 3, (
        f"this thread ran only {inside} times in the middle half of a {1e3 * (t1 - t0):.0f} ms step"
    )


def test_a_second_thread_gets_a_clear_error_and_changes_nothing() -> None:
    """One Batch serves one call at a time: while `step` runs with the GIL released, a
    call from another thread raises ConcurrentUseError (PyO3's borrow flag said only
    "Already borrowed"), and the stepping thread's flight is unchanged by it."""
    from flapmav_env.errors import ConcurrentUseError

    p = VehicleParams.nominal()
    x0 = hover_limit_cycle(p)
    b = Batch(p, num_vehicles=64, initial_state=x0, num_threads=1)
    alone = Batch(p, num_vehicles=64, initial_state=x0, num_threads=1)
    alone.step(400)
    trim = b.inputs  # (setting them again before the step takes the batch changes nothing)
    t = threading.Thread(target=b.step, args=(400,))
    t.start()
    refused: list[str] = []
    while t.is_alive():
        for call in (lambda: b.set_inputs(trim), lambda: b.states):
            try:
                call()
            except ConcurrentUseError as e:
                refused.append(str(e))
        time.sleep(0.0005)
    t.join()
    assert refused, "the step ended before this thread could try"
    assert refused[0].startswith("this Batch is in use by another thread's call")
    np.testing.assert_array_equal(b.states, alone.states)


def test_a_controller_bank_acts_without_the_gil_and_refuses_a_second_thread() -> None:
    """`ControllerBank.act` integrates each prefilter over the time since its last
    update, which for a long gap takes a while: it runs with the GIL released (this
    thread runs meanwhile), a second thread's call raises ConcurrentUseError, and the
    outputs equal a bank's that acted undisturbed."""
    from flapmav_env import ControllerBank
    from flapmav_env.errors import ConcurrentUseError

    n = 10_000
    x, c = np.zeros((n, 12)), np.tile([0.0, 1.0, 0.5, 0.2], (n, 1))
    bank, alone = ControllerBank(n), ControllerBank(n)
    for b in (bank, alone):
        b.act(x, c, np.zeros(n))
    want = alone.act(x, c, np.full(n, 20.0))
    got: list[np.ndarray] = []
    t = threading.Thread(target=lambda: got.append(bank.act(x, c, np.full(n, 20.0))))
    t.start()
    refused: list[str] = []
    while t.is_alive():
        # (An index out of range: a call that gets the bank changes nothing.)
        try:
            bank.reset(n, [0.0, 0.0, 0.0, 0.0])
        except ConcurrentUseError as e:
            refused.append(str(e))
        except errors.FlapMAVError:
            pass
        time.sleep(0.0005)
    t.join()
    assert refused, "the update ended before this thread could try (or held the GIL)"
    assert refused[0].startswith("this ControllerBank is in use by another thread's call")
    np.testing.assert_array_equal(got[0], want)


def test_frame_split_records_means_and_threads_consistently() -> None:
    """The opt-in frame split (6 steps/beat): recording leaves the trajectory
    bit-identical and its samples equal a vehicle stopped there; the beat mean
    equals the impulse split's at 128 steps/beat; thread count changes no bit."""
    p = VehicleParams.nominal()
    x0 = hover_limit_cycle(p)
    rec = Batch(p, initial_state=x0, integrator="frame_split")
    plain = Batch(p, initial_state=x0, integrator="frame_split")
    assert rec.steps_per_beat == 6
    times, states = rec.step_recorded(2, samples_per_beat=16)
    plain.step(2)
    assert np.array_equal(rec.states, plain.states)
    probe = Batch(p, initial_state=x0, integrator="frame_split")
    probe.advance(float(times[0, 4]))
    scale = np.abs(states[0]).max(axis=0) + 1e-30
    # (A sample is one step of the same scheme from its step's start; the probe
    # reaches the time through different steps, so they agree to the scheme's accuracy.)
    assert np.all(np.abs(states[0, 4] - probe.states[0]) <= 1e-7 * scale)
    fine = Batch(p, initial_state=x0, steps_per_beat=128)
    fine.step(2)
    # Relative to each component's within-beat range: measured 2.8e-8 (the
    # impulse split at its default 20 steps/beat: 1.5e-7).
    span = np.ptp(states[0], axis=0) + 1e-30
    err = np.abs(plain.last_beat_mean[0] - fine.last_beat_mean[0]) / span
    assert np.all(err <= 5e-8), err
    outs = []
    for threads in (1, 2):
        b = _mixed(24, threads)
        b2 = Batch(b.params, integrator="frame_split", num_threads=threads)
        b2.set_inputs(b.inputs.copy())
        b2.step(3)
        outs.append(b2.states)
    assert np.array_equal(outs[0], outs[1])


def test_stroke_rule_option_matters_only_where_the_wing_runs_backwards() -> None:
    """`stroke_rule="thesis"` picks the stroke form by the segment, "physical" by the sign
    of μ̇ (docs/model.md): they differ when a1 < a2·cos ε (the wing moves backwards in a
    continuity patch) and agree bit for bit at a1 = a2."""
    p = VehicleParams(patch_width_rad=0.1)
    x0 = hover_limit_cycle(p)
    flown = {}
    for rule in ("thesis", "physical"):
        for a1, a2 in ((0.3, 0.6), (0.5, 0.5)):
            b = Batch(p, initial_state=x0, stroke_rule=rule)
            b.set_inputs(np.array([[0.0, 0.0, a1, a1, a2, a2]]))
            b.step(3)
            flown[rule, a1] = b.states[0]
    backwards = flown["thesis", 0.3] - flown["physical", 0.3]
    assert np.abs(backwards).max() > 1e-3 * np.abs(flown["physical", 0.3]).max()  # measured 2.7x
    np.testing.assert_array_equal(flown["thesis", 0.5], flown["physical", 0.5])
