"""Every bad input raises the documented exception; none panics."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import flapmav_env
from flapmav_env import (
    Batch,
    ControllerBank,
    EnvCore,
    VehicleParams,
    cycle_average,
    errors,
    hover_limit_cycle,
    wing_loads,
)

TRIM = np.array([[0.0, 0.0, 0.5, 0.5, 0.5, 0.5]])


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("mass_kg", -1.0, "(0, 1] kg"),
        ("mass_kg", float("nan"), "(0, 1] kg"),
        ("alpha_deg", 90.0, "(0, 90) deg"),
        ("patch_width_rad", 1.0, "[0, pi/4] rad"),
        ("inertia_yy_kg_m2", 0.0, "[1e-20, 1] kg m^2"),
        ("chord_station_m", 0.02, "(0, wing_length_m) m"),
        ("air_density_kg_m3", float("inf"), "(0, 10] kg/m^3"),
    ],
)
def test_invalid_parameters_name_field_and_range(field: str, value: float, allowed: str) -> None:
    with pytest.raises(errors.InvalidParameterError) as exc:
        VehicleParams(**{field: value})
    assert field in str(exc.value) and allowed in str(exc.value)
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, errors.FlapMAVError)


def test_unknown_and_mistyped_parameters() -> None:
    with pytest.raises(errors.InvalidParameterError, match="unknown parameter `mas_kg`"):
        VehicleParams(mas_kg=1e-4)
    with pytest.raises(errors.DTypeError, match="mass_kg"):
        VehicleParams(mass_kg="heavy")  # type: ignore[arg-type]
    with pytest.raises(errors.DTypeError, match=r"`mass_kg` must be a real number, got bool"):
        VehicleParams(mass_kg=True)
    assert VehicleParams(mass_kg=np.float32(9e-5)).mass_kg == pytest.approx(9e-5)
    with pytest.raises(TypeError):
        VehicleParams(1e-4)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("row", "field"),
    [
        ([1.0, 0.0, 0.5, 0.5, 0.5, 0.5], "uRW"),
        ([0.0, -1.0, 0.5, 0.5, 0.5, 0.5], "uLW"),
        ([0.0, 0.0, 1.01, 0.5, 0.5, 0.5], "aRW1"),
        ([0.0, 0.0, 0.5, -0.1, 0.5, 0.5], "aLW1"),
        ([0.0, 0.0, 0.5, 0.5, np.nan, 0.5], "aRW2"),
        ([0.0, 0.0, 0.5, 0.5, 0.5, np.inf], "aLW2"),
    ],
)
def test_out_of_range_inputs(row: list[float], field: str) -> None:
    b = Batch(VehicleParams.nominal(), num_vehicles=2)
    before = b.inputs
    with pytest.raises(errors.InvalidInputError) as exc:
        b.set_inputs(np.array([TRIM[0], row]))
    msg = str(exc.value)
    assert field in msg and "vehicle 1" in msg
    # Validation happens before anything applies.
    np.testing.assert_array_equal(b.inputs, before)


def test_wrong_shapes_and_dtypes() -> None:
    b = Batch(VehicleParams.nominal(), num_vehicles=2)
    with pytest.raises(errors.ShapeError, match=r"shape \(2, 6\)"):
        b.set_inputs(np.zeros((3, 6)))
    with pytest.raises(errors.ShapeError):
        b.set_inputs(np.zeros(12))
    with pytest.raises(errors.DTypeError, match="float64"):
        b.set_inputs(np.zeros((2, 6), dtype=np.float32))
    with pytest.raises(errors.DTypeError):
        b.set_inputs([[0.0] * 6] * 2)  # type: ignore[arg-type]
    with pytest.raises(errors.ShapeError):
        b.set_states(np.zeros((2, 11)))
    with pytest.raises(errors.InvalidInputError, match="theta"):
        b.set_states(np.array([[0, 0, 0, 0, np.pi / 2, 0, 0, 0, 0, 0, 0, 0]] * 2, dtype=float))
    with pytest.raises(errors.InvalidInputError, match="finite"):
        b.set_states(np.full((2, 12), np.nan))
    with pytest.raises(errors.InvalidInputError, match="carrier_rad_s"):
        b.set_carriers(np.array([1500.0, -1.0]))
    with pytest.raises(errors.ShapeError):
        b.set_carriers(np.array([1500.0]))


def test_non_contiguous_arrays_are_read_in_logical_order() -> None:
    # C-contiguous arrays are copied as one slice, others element by element:
    # both must give the same rows.
    rows = np.array([[0.01, -0.02, 0.5, 0.51, 0.49, 0.52], [-0.03, 0.04, 0.48, 0.5, 0.53, 0.47]])
    wide = np.zeros((2, 12))
    wide[:, ::2] = rows
    for layout in (rows, np.asfortranarray(rows), wide[:, ::2], rows[::-1][::-1], rows.T.copy().T):
        b = Batch(VehicleParams.nominal(), num_vehicles=2)
        b.set_inputs(layout)
        np.testing.assert_array_equal(b.inputs, rows)
    states = np.arange(24, dtype=float).reshape(12, 2).T * 1e-3
    assert not states.flags.c_contiguous
    b = Batch(VehicleParams.nominal(), num_vehicles=2)
    b.set_states(states)
    np.testing.assert_array_equal(b.states, states)


def test_invalid_configs() -> None:
    p = VehicleParams.nominal()
    for kwargs, field in [
        ({"steps_per_beat": 2}, "steps_per_beat"),
        ({"steps_per_beat": -5}, "steps_per_beat"),
        ({"integrator": "euler"}, "integrator"),
        ({"fidelity": "cfd"}, "fidelity"),
        ({"stroke_rule": "up"}, "stroke_rule"),
        ({"num_threads": 0}, "num_threads"),
        ({"num_vehicles": 0}, "num_vehicles"),
    ]:
        with pytest.raises(errors.InvalidConfigError, match=field):
            Batch(p, **kwargs)  # type: ignore[arg-type]
    with pytest.raises(errors.DTypeError, match="params"):
        Batch(3.0)  # type: ignore[arg-type]
    with pytest.raises(errors.DTypeError, match=r"params\[1\]"):
        Batch([p, "x"])  # type: ignore[list-item]
    b = Batch(p)
    with pytest.raises(errors.InvalidConfigError, match="num_beats"):
        b.step(-1)
    with pytest.raises(errors.InvalidConfigError, match="duration_s"):
        b.advance(float("nan"))
    with pytest.raises(errors.InvalidConfigError, match="indices"):
        b.reset(np.zeros((1, 12)), indices=[5])
    with pytest.raises(errors.InvalidInputError, match="lambda_rad"):
        wing_loads(p, "right", 7.0, 0.5, 0.5, 0.0, 1500.0)
    with pytest.raises(errors.InvalidConfigError, match="wing"):
        cycle_average(p, "middle", 0.5, 0.5, 0.0, 1500.0)  # type: ignore[arg-type]
    with pytest.raises(errors.InvalidInputError, match="carrier_rad_s"):
        hover_limit_cycle(p, carrier_rad_s=0.0)


def test_divergence_is_flagged_per_vehicle() -> None:
    bad = VehicleParams(inertia_yy_kg_m2=1e-16)
    good = VehicleParams.nominal()
    b = Batch([good, bad])
    b.set_inputs(np.array([TRIM[0], [0.0, 0.0, 0.9, 0.9, 0.1, 0.1]]))
    b.step(200)
    assert b.diverged.tolist() == [False, True]
    # (J_yy 1e-16 pitches it up without bound: the rate bound trips first.)
    assert b.divergence_reasons == [None, "runaway"]
    assert np.all(np.isfinite(b.states))
    alone = Batch([good])
    alone.set_inputs(TRIM.copy())
    alone.step(200)
    np.testing.assert_array_equal(alone.states[0], b.states[0])
    # A reset clears the flag.
    b.reset(np.zeros((2, 12)))
    assert not b.diverged.any()


def test_params_roundtrip_and_pickle() -> None:
    p = VehicleParams(mass_kg=8e-5, patch_width_rad=0.05)
    assert pickle.loads(pickle.dumps(p)) == p
    assert VehicleParams(**p.to_dict()) == p
    assert p.replace(alpha_deg=40.0).alpha_deg == 40.0
    assert eval(repr(p), {"VehicleParams": VehicleParams}) == p
    assert VehicleParams.field_names()[0] == "mass_kg"
    # Hashable, consistently with ==: parameter sets can key dicts and caches.
    assert hash(pickle.loads(pickle.dumps(p))) == hash(p)
    assert len({p, VehicleParams(**p.to_dict()), VehicleParams()}) == 2
    assert hash(VehicleParams(root_dz_right_m=-0.0)) == hash(VehicleParams(root_dz_right_m=0.0))


def test_reward_overrides_are_validated_and_applied() -> None:
    import gymnasium as gym

    for reward, field in [
        ({"effort_weigh": 0.1}, "effort_weigh"),
        ({"position_scale_m": 0.0}, "position_scale_m"),
        ({"crash_penalty": -1.0}, "crash_penalty"),
        ({"effort_weight": float("nan")}, "effort_weight"),
    ]:
        with pytest.raises(errors.InvalidConfigError, match=field):
            gym.make("FlapMAV-Hover-v0", reward=reward)
    a = np.full(6, 0.5, np.float32)
    terms = []
    for reward in (None, {"effort_weight": 0.5}):
        env = gym.make("FlapMAV-Hover-v0", reward=reward)
        env.reset(seed=0)
        terms.append(env.step(a)[4]["reward_effort"])
    # effort = −w · mean(a²) = −w · 0.25: default w = 0.02, overridden 0.5.
    assert terms[0] == pytest.approx(-0.005, abs=1e-12)
    assert terms[1] == pytest.approx(-0.125, abs=1e-12)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda v: Batch(VehicleParams.nominal(), num_vehicles=v), "num_vehicles"),
        (lambda v: Batch(VehicleParams.nominal(), num_threads=v), "num_threads"),
        (lambda v: Batch(VehicleParams.nominal(), steps_per_beat=v), "steps_per_beat"),
        (lambda v: Batch(VehicleParams.nominal()).step(v), "num_beats"),
        (lambda v: Batch(VehicleParams.nominal()).step_recorded(1, v), "samples_per_beat"),
        (lambda v: EnvCore(v), "num_envs"),
        (lambda v: EnvCore(1, wingbeats_per_step=v), "wingbeats_per_step"),
        (lambda v: ControllerBank(v), "num_envs"),
    ],
)
def test_integer_arguments_name_field_and_range(make, field: str) -> None:  # type: ignore[no-untyped-def]
    # Not a bare TypeError/OverflowError (OverflowError is not a ValueError).
    for wrong_type in (2.5, True, "3"):
        with pytest.raises(errors.DTypeError, match=rf"`{field}` must be an integer in \["):
            make(wrong_type)
    for out_of_range in (-1, 2**70):
        with pytest.raises(errors.InvalidConfigError, match=rf"`{field}` must be in \["):
            make(out_of_range)
    make(np.int64(8))  # NumPy integers are integers


def test_controller_bank_rejects_non_finite_values_and_stays_usable() -> None:
    x = np.tile(hover_limit_cycle(VehicleParams.nominal()), (2, 1))
    c, t = np.zeros((2, 4)), np.array([0.01, 0.01])
    fresh, bank = ControllerBank(2), ControllerBank(2)
    for b in (fresh, bank):
        b.reset(0, [0.0, 0.0, 0.0, 0.0])
        b.reset(1, np.zeros(4))
    bad = x.copy()
    bad[1, 10] = np.nan
    with pytest.raises(errors.InvalidInputError, match="`measured` of vehicle 1"):
        bank.act(bad, c, t)
    with pytest.raises(errors.InvalidInputError, match="`commands` of vehicle 0"):
        bank.act(x, np.array([[np.inf, 0, 0, 0], [0, 0, 0, 0]]), t)
    with pytest.raises(errors.InvalidInputError, match="`times`"):
        bank.act(x, c, np.array([0.01, np.nan]))
    with pytest.raises(errors.InvalidInputError, match="first_command"):
        bank.reset(0, [0.0, np.nan, 0.0, 0.0])
    with pytest.raises(errors.ShapeError, match="4 entries"):
        bank.reset(0, [0.0, 0.0, 0.0])
    # Nothing moved: the bank computes what a bank that never saw the bad values does.
    np.testing.assert_array_equal(bank.act(x, c, t), fresh.act(x, c, t))


@pytest.mark.skipif(sys.platform != "linux", reason="address-space limit via RLIMIT_AS")
def test_an_allocation_too_large_raises_memory_error() -> None:
    # 10^7 vehicles (an allowed count, ~20 GB), 10^6 envs (~3 GB) and a recording of
    # 10^3 vehicles × 10^5 beats × 4096 samples under a 1 GiB address-space limit (the
    # interpreter with flapmav_env imported uses ~120 MB): a MemoryError naming the
    # field, not an abort of the interpreter.
    code = (
        "from flapmav_env import Batch, EnvCore, VehicleParams\n"
        "for make in (\n"
        "    lambda: Batch(VehicleParams(), num_vehicles=10**7),\n"
        "    lambda: EnvCore(10**6),\n"
        "    lambda: Batch(VehicleParams(), num_vehicles=1000).step_recorded(100000, 4096),\n"
        "):\n"
        "    try:\n"
        "        make()\n"
        "    except MemoryError as e:\n"
        "        print('MemoryError:', e)\n"
    )

    import resource

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))

    # One BLAS thread: OpenBLAS reserves address space per thread at import.
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code], preexec_fn=limit, capture_output=True, text=True, timeout=120, env=env
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("MemoryError: not enough memory for `") == 3, out.stdout
    assert "`num_vehicles`" in out.stdout and "`num_envs`" in out.stdout and "`samples`" in out.stdout


@pytest.mark.skipif(sys.platform != "linux", reason="MemAvailable of /proc/meminfo, RLIMIT_AS")
def test_a_request_above_the_free_memory_raises_before_anything_is_allocated() -> None:
    # Linux grants a reservation beyond the free memory and kills the process as it
    # is written, so a recording or a set of recorded flights larger than the memory
    # available must be refused up front. Each request below is 4x the available
    # memory; the address-space limit (the available memory) makes a regression fail
    # as a plain reservation error instead of exhausting the machine.
    info = dict(line.split(":", 1) for line in open("/proc/meminfo"))
    avail = int(info["MemAvailable"].split()[0]) * 1024
    if avail < 2**30:
        pytest.skip("the interpreter needs ~1 GiB of address space under the limit")
    per_beat = 1024 * 4096 * 13 * 8  # the output arrays (the core's buffers are per piece)
    beats = -(-4 * avail // per_beat)
    per_flight = int(1e4 * 240.99 * 2 * 1.1) * 432 * 2  # log and its NumPy copy
    flights = -(-4 * avail // per_flight)
    code = (
        "from flapmav_env import Batch, VehicleParams, fly_missions\n"
        "b = Batch(VehicleParams(), num_vehicles=1024)\n"
        "for make in (\n"
        f"    lambda: b.step_recorded({beats}, 4096),\n"
        f"    lambda: fly_missions([dict(duration_s=1e4, record=True)] * {flights}),\n"
        "):\n"
        "    try:\n"
        "        make()\n"
        "    except MemoryError as e:\n"
        "        print('MemoryError:', e)\n"
        "print('time', float(b.time_s.max()))\n"
    )

    import resource

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (avail, avail))

    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code], preexec_fn=limit, capture_output=True, text=True, timeout=120, env=env
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 3, out.stdout
    for line, field in zip(lines, ("samples", "record"), strict=False):
        assert line.startswith(f"MemoryError: not enough memory for `{field}`: "), out.stdout
        assert line.endswith(" available"), out.stdout
    assert lines[2] == "time 0.0", out.stdout  # nothing was flown


def test_audit_defects_stay_fixed(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Findings of a bad-input audit (session 15): each used to hang, crash later or
    fail without naming the field."""
    from flapmav_env import Randomization, climb_stability
    from flapmav_env.mission import fly_mission

    # A NaN speed stalled the eigenvalue iteration forever.
    for bad in (float("nan"), float("inf"), 1e3):
        with pytest.raises(errors.InvalidInputError, match=r"speeds\[1\].*\|u0\| <= 100 m/s"):
            climb_stability([0.1, bad])
    # A vehicle that diverged in the first (trim) beat of a beat-mean measurement
    # stopped advancing, and the mission loop waited for its first mean forever.
    r = fly_mission(duration_s=0.02, record=False, initial_state=[0.0] * 9 + [3e4, 0.0, 0.0])
    assert r["lost_reason"] == "diverged" and r["lost_at_s"] is not None and r["lost_at_s"] < 0.01
    # Absurd but in-range fields: caught through the hover rate they imply.
    with pytest.raises(errors.InvalidParameterError, match=r"omega_star_rad_s.*\[1, 1e5\] rad/s"):
        VehicleParams(mass_kg=1e-300)
    # Finite runaways are flagged, not stepped towards overflow; huge states and
    # commands are refused with the range (and huge values print in exponent form).
    with pytest.raises(
        errors.InvalidInputError, match=r"state\[5\] \(psi\).*= -7e266: allowed finite, \|value\| <= 1e9"
    ):
        Batch([VehicleParams.nominal()]).set_states(np.array([[0, 0, 0, 0, 0, -7e266] + [0] * 6], float))
    with pytest.raises(errors.InvalidConfigError, match=r"schedule.*<= 1e6"):
        fly_mission(duration_s=0.1, schedule=[(0.0, [1e300, 0, 0, 0])])
    # A randomisation that validates draws only valid vehicles.
    with pytest.raises(errors.InvalidConfigError, match=r"root_dx_m.*\[0, 0.01\]"):
        Randomization(root_dx_m=1.0)
    with pytest.raises(errors.InvalidConfigError, match="eps_range_rad"):
        Randomization(eps_range_rad="ab")  # type: ignore[arg-type]
    hash(Randomization(eps_range_rad=[0.05, 0.1]))  # type: ignore[arg-type]
    from flapmav_env import output_selection

    with pytest.raises(errors.InvalidConfigError, match="4 different states"):
        output_selection(VehicleParams.nominal(), ["x", "y", "x", "phi"])
    # `--json` output is strict JSON: non-finite numbers become null.
    import json

    from flapmav_env.mission import jsonable

    assert json.dumps(jsonable({"a": float("nan"), "b": np.array([np.inf, 1.0])}), allow_nan=False) == (
        '{"a": null, "b": [null, 1.0]}'
    )


def test_sb3_adapter_validates_like_the_gymnasium_envs() -> None:
    import gymnasium as gym

    from flapmav_env.sb3 import FlapMAVVecEnv

    v = FlapMAVVecEnv(2)
    with pytest.raises(gym.error.ResetNeeded):
        v.step(np.zeros((2, 6), np.float32))
    v.reset()
    for bad in (np.zeros((2, 6), int), np.full((2, 6), 1j), np.full((2, 6), "x")):
        with pytest.raises(errors.DTypeError, match="float32 or float64"):
            v.step(bad)
    with pytest.raises(errors.InvalidInputError, match="action"):
        v.step(np.full((2, 6), np.nan))
    with pytest.raises(RuntimeError, match="step_async"):
        v.step_wait()  # the rejected actions are not kept for a retry
    # Clipped to the box, as the single env does: the box's edge, bit for bit.
    huge, edge = FlapMAVVecEnv(2, seed=3), FlapMAVVecEnv(2, seed=3)
    huge.reset()
    edge.reset()
    obs, *_ = huge.step(np.full((2, 6), 1e300))
    np.testing.assert_array_equal(obs, edge.step(np.full((2, 6), 1.0))[0])
    with pytest.raises(errors.InvalidConfigError, match=r"indices.*\[-2, 1\], got 5"):
        v.get_attr("task", indices=[5])
    with pytest.raises(errors.InvalidConfigError, match="shared by all 2 envs"):
        v.set_attr("foo", 1, indices=[0])
    with pytest.raises(NotImplementedError, match="rows of one native driver"):
        v.env_method("reset", indices=[0])
    assert v.get_attr("spec") == [None, None]
    assert v.seed(np.int64(5)) == [5, 6]
    v.reset()  # NumPy-integer seeds work (they reached Gymnasium's seeding as np.int64)
    assert v.seed(2**40) == [2**40, 2**40 + 1]  # any non-negative integer, as NumPy seeds
    v.reset()
    for bad_seed in ("1", -1, 1.5, True):
        with pytest.raises(errors.InvalidConfigError, match="`seed` must be a non-negative integer or None"):
            v.seed(bad_seed)  # type: ignore[arg-type]
    assert v.get_attr("np_random", np.int64(1))[0] is v.driver.rngs[1]


def test_gymnasium_env_seeds_are_checked_with_a_flapmav_error() -> None:
    """`reset(seed=...)` of the single and the vector env: a bad seed is an
    InvalidConfigError (a FlapMAVError), not Gymnasium's generic error."""
    from flapmav_env.envs import FlapMAVVectorEnv

    env = gym.make("FlapMAV-Hover-v0")
    vec = FlapMAVVectorEnv(2)
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(errors.InvalidConfigError, match="`seed` must be a non-negative integer"):
            env.reset(seed=bad)  # type: ignore[arg-type]
    for bad in (-1, np.int64(-3)):
        with pytest.raises(errors.InvalidConfigError, match="`seed` must be a non-negative integer"):
            vec.reset(seed=bad)
    a, _ = env.reset(seed=np.int64(7))  # NumPy integers are seeds too
    b, _ = env.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    obs, _ = vec.reset(seed=7)
    np.testing.assert_array_equal(obs[0], b)


def test_cli_bad_files_exit_2_with_a_message(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from flapmav_env.cli import main

    (tmp_path / "bad.json").write_text("{bad")
    (tmp_path / "list.json").write_text("[1]")
    run = str(tmp_path / "r")
    cases = [
        (["figures", "--out", "/proc/x"], "cannot create the output directory"),
        (["train", "--out", run, "--config", str(tmp_path / "bad.json")], "not a readable JSON"),
        (["train", "--out", run, "--config", str(tmp_path / "list.json")], "JSON object"),
        (["train", "--out", run, "--resume", "/nonexistent.zip"], "no such checkpoint"),
    ]
    for argv, msg in cases:
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2, argv
        assert msg in capsys.readouterr().err, argv


def test_env_arguments_of_the_wrong_type_are_named() -> None:
    import gymnasium as gym

    for kw, field in [
        ({"control": None}, "`control` must be a string"),
        ({"integrator": 3}, "`integrator` must be a string"),
        ({"duration_s": "abc"}, "`duration_s` must be a real number"),
        ({"duration_s": True}, "`duration_s` must be a real number"),
        ({"reward": {"effort_weight": "x"}}, r"`reward\['effort_weight'\]` must be a real number"),
    ]:
        with pytest.raises(errors.DTypeError, match=field):
            gym.make("FlapMAV-Hover-v0", **kw)
    # One flight-length limit for episodes, missions and batch calls, stated in full.
    from flapmav_env.mission import fly_mission

    for bad in (float("inf"), float("nan"), 0.0, -1.0, 1e5):
        with pytest.raises(errors.InvalidConfigError, match=r"`duration_s`.*finite and in \(0, 1e4\] s"):
            gym.make("FlapMAV-Hover-v0", duration_s=bad)
    with pytest.raises(errors.InvalidConfigError, match=r"`duration_s`.*finite and in \(0, 1e4\] s"):
        fly_mission(duration_s=1e9, record=False)
    with pytest.raises(errors.InvalidConfigError, match=r"`duration_s`.*finite and in \[0, 1e4\] s"):
        Batch(VehicleParams()).advance(1e5)
    gym.make("FlapMAV-Hover-v0", duration_s=1e4)  # the limit itself is allowed


def test_fuzz_findings_stay_fixed() -> None:
    """Session 16's fuzzing: two hangs, silent NaN/-inf, wrong geometry, a state the
    simulator produced but would not take back."""
    import gymnasium as gym

    bank = ControllerBank(1)
    bank.reset(0, [0.0, 0.0, 0.0, 0.0])
    z12, z4 = np.zeros((1, 12)), np.zeros((1, 4))
    bank.act(z12, z4, np.array([0.0]))
    # A 1e9-s jump used to integrate the prefilters for hours with the GIL held.
    for t in (1e9, -1.0):
        with pytest.raises(errors.InvalidInputError, match=r"times .*\[0, 1e4\] s"):
            bank.act(z12, z4, np.array([t]))
    bank.act(z12, z4, np.array([5.0]))  # a plain gap still works
    # A denormal inertia stalled the normal form's eigenvalue iteration forever.
    for field in ("inertia_xx_kg_m2", "inertia_yy_kg_m2", "inertia_zz_kg_m2"):
        with pytest.raises(errors.InvalidParameterError, match=rf"`{field}` = 1e-310: allowed \[1e-20, 1\]"):
            VehicleParams(**{field: 1e-310})
    # Tiny scales squared underflowed: a -inf or NaN reward.
    with pytest.raises(
        errors.InvalidConfigError, match=r"reward\.attitude_scale_rad.*\[1e-6, 1e6\], got 1e-200"
    ):
        gym.make("FlapMAV-Hover-v0", reward={"attitude_scale_rad": 1e-200})
    # A tiny carrier gave NaN offsets.
    with pytest.raises(errors.InvalidInputError, match=r"carrier_rad_s.*\[1, 1e5\]"):
        hover_limit_cycle(VehicleParams(), 1e-200)
    # A chord station just inside the tip: the planform moments lost every digit.
    p = VehicleParams(chord_station_m=float(np.nextafter(0.015, 0)))
    c, r = p.chord_m, p.wing_length_m
    assert p.area_moment_m4() == pytest.approx(c * r**3 / 4, rel=1e-12)  # the all-inboard triangle
    assert p.y_cp_m() == pytest.approx(0.8 * r, rel=1e-12)
    # θ = 1.50096 flies on (no gimbal lock until |cos θ| < 1e-6), so it can be set again.
    b = Batch(VehicleParams())
    b.reset(np.array([[0, 0, 0, 0, 1.4999999] + [0] * 7], float))
    b.step(1)
    assert b.states[0, 4] > 1.5 and not b.diverged[0]
    b.set_states(b.states)
    with pytest.raises(errors.InvalidInputError, match="theta"):
        b.set_states(np.array([[0, 0, 0, 0, np.pi / 2] + [0] * 7], float))


def test_vehicle_params_arguments_and_flight_lists_are_named() -> None:
    """A wrong `params`/`design` names the argument in the message (PyO3's own
    TypeError named it only in a note); `fly_missions` names the failing flight."""
    from flapmav_env import _core

    for call, field in [
        (lambda: hover_limit_cycle("nominal"), "params"),  # type: ignore[arg-type]
        (lambda: _core.linear_cdm(None), "params"),  # type: ignore[arg-type]
        (lambda: _core.lqi_gains(3), "params"),  # type: ignore[arg-type]
        (lambda: ControllerBank(2, design={"mass_kg": 1e-4}), "design"),  # type: ignore[arg-type]
        (lambda: Batch(VehicleParams()).set_vehicle_params(0, 1.0), "params"),  # type: ignore[arg-type]
    ]:
        with pytest.raises(errors.DTypeError, match=rf"`{field}` must be a VehicleParams .*got \w+"):
            call()
    assert _core.lqi_gains(None)["Kx"] == _core.lqi_gains(VehicleParams())["Kx"]
    with pytest.raises(errors.DTypeError, match=r"`flights\[1\]` must be a dict of options, got str"):
        _core.fly_missions([{}, "nominal"])  # type: ignore[list-item]
    with pytest.raises(errors.DTypeError, match="`flights` must be a sequence"):
        _core.fly_missions(3)  # type: ignore[arg-type]
    with pytest.raises(errors.InvalidConfigError, match=r"^flights\[2\]: `case`"):
        _core.fly_missions([{}, {}, {"case": "windy"}])


def test_env_core_steps_only_started_episodes() -> None:
    """`EnvCore.step` used to fly a never-reset slot as the default vehicle."""
    core = EnvCore(2)
    a = np.zeros((2, 6))
    with pytest.raises(errors.InvalidConfigError, match=r"env 0 has no episode yet"):
        core.step(a)
    x0 = hover_limit_cycle(VehicleParams())
    core.reset([0], [VehicleParams()], x0[None, :], [[(0.0, [0.0, 0.0, 0.0, 0.0])]])
    with pytest.raises(errors.InvalidConfigError, match=r"env 1 has no episode yet"):
        core.step(a)
    core.reset([1], [VehicleParams()], x0[None, :], [[(0.0, [0.0, 0.0, 0.0, 0.0])]])
    assert np.isfinite(core.step(a)["obs"]).all()


def test_public_fly_missions_names_the_flight() -> None:
    from flapmav_env.mission import fly_mission, fly_missions

    for flights, msg in [
        ([{}, "nominal"], r"`flights\[1\]` must be a dict of options, got str"),
        ([{}, None], r"`flights\[1\]` must be a dict of options, got NoneType"),
        (3, "`flights` must be a sequence of option dicts, got int"),
        ("abc", "`flights` must be a sequence of option dicts, got str"),
    ]:
        with pytest.raises(errors.DTypeError, match=msg):
            fly_missions(flights)  # type: ignore[arg-type]
    with pytest.raises(errors.InvalidConfigError, match=r"^flights\[1\]: `case`"):
        fly_missions([{"fidelity": "averaged"}, {"case": "windy"}])
    with pytest.raises(errors.InvalidConfigError, match=r"^`case` must be 'nominal' or 'perturbed'"):
        fly_mission(case="windy")  # one flight: no list index
    from flapmav_env import _core

    with pytest.raises(errors.DTypeError, match="`flights` must be a sequence"):
        _core.fly_missions("abc")  # type: ignore[arg-type]
    x0 = hover_limit_cycle(VehicleParams())[None, :]
    with pytest.raises(errors.DTypeError, match=r"`params\[0\]` must be a VehicleParams"):
        EnvCore(1).reset([0], ["nominal"], x0, [[(0.0, [0.0] * 4)]])  # type: ignore[list-item]


def test_mutation_audit_bounds() -> None:
    """Bounds a mutation audit found unpinned: the last valid index, the runaway limit,
    the residual scale's lower end."""
    p = VehicleParams()
    b = Batch(p)
    with pytest.raises(errors.InvalidConfigError, match=r"`indices\[0\]` must be in \[0, 0\], got 1"):
        b.reset(np.zeros((1, 12)), indices=[1])
    x = hover_limit_cycle(p).copy()
    x[0], x[6] = 1e9 - 1, 1e3  # crosses the 1e9 runaway bound within a beat, still finite
    b = Batch(p, initial_state=x)
    b.set_inputs(np.array([[0, 0, 0.5, 0.5, 0.5, 0.5]]))
    b.step(1)
    assert list(b.diverged) == [True] and b.divergence_reasons == ["runaway"]
    with pytest.raises(errors.InvalidConfigError, match=r"`residual_scale` entries must be in \[0, 100\]"):
        gym.make("FlapMAV-Hover-v0", residual_scale=-0.5)


def test_action_errors_name_the_argument_and_index_of_each_api() -> None:
    """The single env names `action`[k] of its (6,) action; the vector env and the SB3
    adapter name `actions`[i, k] of their (N, 6) batch."""
    import gymnasium as gym

    from flapmav_env.envs import FlapMAVVectorEnv
    from flapmav_env.sb3 import FlapMAVVecEnv

    env = gym.make("FlapMAV-Hover-v0")
    env.reset(seed=0)
    a = np.zeros(6, np.float32)
    a[2] = np.nan
    with pytest.raises(errors.InvalidInputError, match=r"^`action`\[2\] = nan: must be finite"):
        env.step(a)
    vec = FlapMAVVectorEnv(2)
    vec.reset(seed=0)
    b = np.zeros((2, 6))
    b[1, 3] = np.inf
    with pytest.raises(errors.InvalidInputError, match=r"^`actions`\[1, 3\] = inf: must be finite"):
        vec.step(b)
    with pytest.raises(errors.DTypeError, match=r"^`actions` must be float32 or float64"):
        vec.step(np.zeros((2, 6), int))
    sb3 = FlapMAVVecEnv(2, seed=0)
    sb3.reset()
    with pytest.raises(errors.InvalidInputError, match=r"^`actions`\[1, 3\] = inf"):
        sb3.step(b)


def test_session22_review_findings_stay_fixed(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Session 22's bad-input review: each case once raised a raw error or reported
    numbers that were not measured."""
    from flapmav_env.figures import thesis_figures
    from flapmav_env.mission import fly_mission, format_table
    from flapmav_env.randomization import Randomization
    from flapmav_env.sb3 import FlapMAVVecEnv

    # A flight without a controller update has no errors to report (not zeros).
    r = fly_mission(initial_state=[1e8] * 12, duration_s=0.05)
    assert r["lost_reason"] == "diverged" and r["updates"] == 0
    assert set(r["max_abs_error"].values()) == {None} and set(r["rms_error"].values()) == {None}
    assert r["max_abs_pitch_rad"] is None and r["input_min"] is None and r["saturation_fraction"] is None
    assert "no controller update" in format_table([("lost at once", r)])
    # ... and figures of such a flight are refused with the reason, not an IndexError.
    with pytest.raises(errors.InvalidConfigError, match="no controller update"):
        thesis_figures(tmp_path, duration_s=1e-3)
    # Schedules name the point; a list pair (as JSON gives it) is accepted.
    assert fly_mission(schedule=[[0.0, [0, 0, 0, 0]]], duration_s=0.02)["updates"] > 0
    with pytest.raises(errors.ShapeError, match=r"`schedule\[0\] command` must have 4 entries"):
        fly_mission(schedule=[(0.0, [0, 0, 0])], duration_s=0.02)
    with pytest.raises(errors.DTypeError, match=r"`schedule\[1\]` must be a pair"):
        fly_mission(schedule=[(0.0, [0, 0, 0, 0]), 5.0], duration_s=0.02)
    with pytest.raises(errors.DTypeError, match=r"`schedule\[0\] time_s` must be a real number, got str"):
        fly_mission(schedule=[("a", [0, 0, 0, 0])], duration_s=0.02)
    # An orbit no simulation may start from is blamed on the parameters.
    tiny = VehicleParams(inertia_xx_kg_m2=1e-20, inertia_yy_kg_m2=1e-20, inertia_zz_kg_m2=1e-20)
    for call in (lambda: hover_limit_cycle(tiny), lambda: fly_mission(plant=tiny, duration_s=0.02)):
        with pytest.raises(
            errors.InvalidParameterError, match=r"`hover limit cycle state\[10\] \(q\) \(from the mass"
        ):
            call()
    # Integers too large for a float are range errors naming the field.
    with pytest.raises(errors.InvalidConfigError, match="eps_range_rad"):
        Randomization(eps_range_rad=(0, 2**1000))
    with pytest.raises(errors.DTypeError, match=r"`reward` keys must be weight names"):
        gym.make("FlapMAV-Hover-v0", reward={1: 1.0})
    # The SB3 adapter refuses to replace what configures its native driver.
    v = FlapMAVVecEnv(np.int64(2))
    assert type(v.num_envs) is int
    for name, value in (
        ("control", "direct"),
        ("task", "track"),
        ("randomization", "default"),
        ("num_envs", 5),
        ("randomize", "none"),  # constructor options the driver does not store as such
        ("duration_s", 0.1),
        ("residual_scale", (1.0,) * 6),
    ):
        with pytest.raises(errors.InvalidConfigError, match=f"`{name}` is fixed when FlapMAVVecEnv is built"):
            v.set_attr(name, value)
    assert v.get_attr("control") == ["residual", "residual"] and v.num_envs == 2
    v.set_attr("note", 1)  # new attributes are still the user's
    assert v.get_attr("note") == [1, 1]
    v.reset()


def test_a_singular_normal_form_is_refused() -> None:
    from flapmav_env import normal_form

    with pytest.raises(errors.InvalidParameterError, match="no normal form"):
        normal_form(VehicleParams(cd_scale=1e-300))
    # B5 B3⁺ of η = q − B5 B3⁺ w (Eq. 6.16): B_A's pitch row B5 is a multiple of its Fz
    # row B3 (Eq. 4.37), so it equals b5 = (B5 G1⁺)_3 = 77.3034 (Eq. 6.14).
    assert normal_form(VehicleParams())["b5_b3_pinv"] == pytest.approx(77.3034, rel=1e-12)


def test_bad_options_are_refused_before_any_output_or_run_directory(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Session 22's review: these printed half their output, or created the run directory,
    before they failed; a repeated reset index silently kept only its last row."""
    import json

    from flapmav_env.cli import main

    for argv, msg in (
        (["demo", "--seconds", "-1"], "--seconds must be finite and in (0, 1e4] s"),
        (["demo", "--steps", "0"], "steps_per_beat"),
    ):
        with pytest.raises(SystemExit) as e:
            main(argv)
        out = capsys.readouterr()
        assert e.value.code == 2 and msg in out.err and out.out == "", argv
    for key, value, msg in (
        ("randomize", "bogus", "`randomize` must be"),
        ("num_envs", 2_000_000, "`num_envs`"),
        ("eval_episodes", 2_000_000, "`eval_episodes` must be at most"),
    ):
        cfg = tmp_path / f"{key}.json"
        cfg.write_text(json.dumps({key: value}))
        run = tmp_path / f"run_{key}"
        with pytest.raises(SystemExit) as e:
            main(["train", "--config", str(cfg), "--out", str(run)])
        assert e.value.code == 2 and msg in capsys.readouterr().err and not run.exists()
    b = Batch(VehicleParams(), num_vehicles=2)
    with pytest.raises(errors.InvalidInputError, match=r"`indices\[1\]` = 0 repeats `indices\[0\]`"):
        b.reset(np.zeros((2, 12)), indices=[0, 0])
    core = EnvCore(2)
    with pytest.raises(errors.InvalidInputError, match="repeats"):
        core.reset([1, 1], [VehicleParams()] * 2, np.zeros((2, 12)), [[(0.0, [0, 0, 0, 0])]] * 2)


def test_native_functions_name_an_argument_of_the_wrong_type() -> None:
    """pyo3 names a wrongly typed argument only in the exception's note; the package's
    functions raise DTypeError (a TypeError) naming it (session 23 review)."""
    import flapmav_env as fe

    p = fe.VehicleParams.nominal()
    cases = [
        (lambda: fe.output_selection(p, 5), "`outputs` of "),  # type: ignore[arg-type]
        # Named by the native extractors themselves (session 25).
        (lambda: fe.climb_stability(p, [0.1]), "`speeds` must be a sequence"),  # type: ignore[arg-type]
        (lambda: fe.climb_stability("abc"), "`speeds` must be a sequence"),  # type: ignore[arg-type]
        (lambda: fe.bessel_integrals(object()), "`a` must be a real number"),  # type: ignore[arg-type]
    ]
    for call, message in cases:
        with pytest.raises(fe.errors.DTypeError, match=message):
            call()
    # A correct call is untouched, and the wrapper keeps the native docstring.
    assert fe.climb_stability([0.1, 0.2], p) == fe._core.climb_stability([0.1, 0.2], p)
    assert fe.climb_stability.__doc__ == fe._core.climb_stability.__doc__


def test_class_options_of_the_wrong_type_name_the_argument() -> None:
    """The native classes' str and float options raise DTypeError naming the
    argument and its choices (PyO3's own conversion named it only in a note);
    huge ints a range error; a number for `residual_scale` is 6 equal scales."""
    p = VehicleParams.nominal()
    cases = [
        (
            lambda: Batch(p, integrator=None),
            "`integrator` must be a str, 'impulse_rk4', 'rk4' or 'frame_split'",
        ),
        (lambda: Batch(p, stroke_rule=1), "`stroke_rule` must be a str"),
        (lambda: Batch(p, fidelity=3.0), "`fidelity` must be a str"),
        (lambda: Batch(p).advance("1"), "`duration_s` must be a real number"),
        (lambda: Batch(p).advance(True), "`duration_s` must be a real number"),
        (lambda: EnvCore(1, control=None), "`control` must be a str, 'direct' or 'residual'"),
        (lambda: EnvCore(1, timing=None), "`timing` must be a str"),
        (lambda: EnvCore(1, measurement=1), "`measurement` must be a str"),
        (lambda: EnvCore(1, duration_s="1"), "`duration_s` must be a real number"),
        (lambda: EnvCore(1, max_position_error_m="1"), "`max_position_error_m` must be a real number"),
        (lambda: EnvCore(1, residual_scale="ab"), r"`residual_scale\[0\]` must be a real number"),
        (lambda: EnvCore(1, reward={1: 1.0}), "`reward` keys must be str"),
        (lambda: EnvCore(1, reward=[("a", 1.0)]), "`reward` must be a dict"),
        (
            lambda: EnvCore(1, reward={"effort_weight": "1"}),
            r"`reward\[\"effort_weight\"\]` must be a real number",
        ),
        (lambda: ControllerBank(1, prefilter=None), "`prefilter` must be a str, 'thesis' or 'gentle'"),
        (lambda: wing_loads(p, None, 0.1, 0.5, 0.5, 0.0, 1500.0), "`wing` must be a str"),
    ]
    # NumPy's booleans as Python's: refused where a number or count is due.
    cases += [
        (lambda: VehicleParams(mass_kg=np.True_), "parameter `mass_kg` must be a real number, got bool"),
        (lambda: Batch(p).step(np.True_), "`num_beats` must be an integer"),
        (lambda: Batch(p).advance(np.False_), "`duration_s` must be a real number"),
    ]
    for call, message in cases:
        with pytest.raises(errors.DTypeError, match=message):
            call()
    with pytest.raises(
        errors.InvalidConfigError,
        match="`integrator` must be 'impulse_rk4', 'rk4' or 'frame_split', got \"x\"",
    ):
        Batch(p, integrator="x")
    with pytest.raises(errors.InvalidConfigError, match="`duration_s` is out of range"):
        Batch(p).advance(10**400)
    with pytest.raises(errors.InvalidInputError, match="`a1` is out of range: an integer too large"):
        wing_loads(p, "right", 0.1, 10**400, 0.5, 0.0, 1500.0)
    with pytest.raises(errors.InvalidConfigError, match="duration_s"):
        gym.make("FlapMAV-Hover-v0", duration_s=10**400)
    # One number is six equal scales, as the Python env's `residual_scale` allows.
    one, six = EnvCore(1, residual_scale=0.5), EnvCore(1, residual_scale=[0.5] * 6)
    x0 = hover_limit_cycle(p)[None, :]
    sched = [[(0.0, [0.0, 0.0, 0.0, 0.0])]]
    for e in (one, six):
        e.reset([0], [p], x0, sched)
        e.step(np.full((1, 6), 0.7))
    np.testing.assert_array_equal(one.reports()["state"], six.reports()["state"])


def test_module_functions_refuse_booleans_for_numbers() -> None:
    """`True` is an int to Python, so PyO3 read it as 1.0: the module functions'
    float arguments (and a mission's numbers) now refuse it, naming the argument."""
    from flapmav_env import _core

    p = VehicleParams.nominal()
    cases = [
        (lambda: wing_loads(p, "right", True, 0.5, 0.5, 0.0, 1500.0), "`lambda_rad`"),
        (lambda: wing_loads(p, "right", 0.1, 0.5, 0.5, 0.0, "1500"), "`carrier_rad_s`"),
        (lambda: cycle_average(p, "right", 0.5, np.True_, 0.0, 1500.0), "`a2`"),
        (lambda: _core.bessel_integrals(True), "`a`"),
        (lambda: _core.control_effectiveness(p, carrier_rad_s=True), "`carrier_rad_s`"),
        (lambda: hover_limit_cycle(p, carrier_rad_s=True), "`carrier_rad_s`"),
        (lambda: _core.climb_stability([0.1, True]), r"`speeds\[1\]`"),
        (lambda: _core.fly_missions([{"eps": True}]), "`eps`"),
        (lambda: _core.fly_missions([{"duration_s": np.True_}]), "`duration_s`"),
        (lambda: _core.fly_missions([{"schedule": [(True, [0, 0, 0, 0])]}]), r"`schedule\[0\] time_s`"),
        (
            lambda: _core.fly_missions([{"schedule": [(0.0, [0, 0, True, 0])]}]),
            r"`schedule\[0\] command\[2\]`",
        ),
        (lambda: _core.fly_missions([{"initial_state": [0.0] * 11 + [True]}]), r"`initial_state\[11\]`"),
    ]
    for call, field in cases:
        with pytest.raises(errors.DTypeError, match=field + " must be a real number, got (bool|str)"):
            call()
    with pytest.raises(errors.DTypeError, match="`speeds` must be a sequence of real numbers, got str"):
        _core.climb_stability("0.1")
    # Numbers of every kind still pass, and None still means the vehicle's ω*.
    w = p.omega_star_rad_s()
    np.testing.assert_array_equal(
        _core.control_effectiveness(p, carrier_rad_s=None), _core.control_effectiveness(p, carrier_rad_s=w)
    )
    assert _core.bessel_integrals(np.float64(0.5))["I5"] == _core.bessel_integrals(0.5)["I5"]
    assert _core.climb_stability([0, np.float32(0.1)])[0] == pytest.approx(0.266, abs=1e-3)


def test_env_core_reset_checks_every_row_before_any_slot_moves() -> None:
    p = VehicleParams.nominal()
    e = EnvCore(2)
    x0 = np.tile(hover_limit_cycle(p), (2, 1))
    sched = [[(0.0, [0.0, 0.0, 0.0, 0.0])]] * 2
    e.reset([0, 1], [p, p], x0, sched)
    for _ in range(5):
        e.step(np.zeros((2, 6)))
    before = e.reports()
    bad = x0.copy()
    bad[1, 0] = np.nan
    with pytest.raises(errors.InvalidInputError, match="state"):
        e.reset([0, 1], [p, p], bad, sched)
    after = e.reports()
    np.testing.assert_array_equal(after["time_s"], before["time_s"])
    np.testing.assert_array_equal(after["state"], before["state"])


def test_controller_bank_refuses_states_and_commands_beyond_the_simulator_ranges() -> None:
    """A measured 1.7e308 once pinned the controller at its input limits for good;
    states are limited to 1e9 and commands to a schedule's ranges, as elsewhere."""
    bank = ControllerBank(1)
    bank.reset(0, [0.0, 0.0, 0.0, 0.0])
    x = hover_limit_cycle(VehicleParams.nominal())[None, :]
    good = bank.act(x, np.zeros((1, 4)), np.array([0.0]))
    with pytest.raises(errors.InvalidInputError, match=r"measured.*1e9"):
        bank.act(np.full((1, 12), 1.7e308), np.zeros((1, 4)), np.array([0.0041]))
    with pytest.raises(errors.InvalidInputError, match=r"commands.*1\.5 rad"):
        bank.act(x, np.array([[0.0, 0.0, 0.0, 5.0]]), np.array([0.0041]))
    with pytest.raises(errors.InvalidInputError, match=r"first_command.*1e6 m"):
        bank.reset(0, [1e300, 0.0, 0.0, 0.0])
    # The refused calls changed nothing: the same update as a fresh bank's.
    fresh = ControllerBank(1)
    fresh.reset(0, [0.0, 0.0, 0.0, 0.0])
    fresh.act(x, np.zeros((1, 4)), np.array([0.0]))
    np.testing.assert_array_equal(
        bank.act(x, np.zeros((1, 4)), np.array([0.0041])), fresh.act(x, np.zeros((1, 4)), np.array([0.0041]))
    )
    assert np.isfinite(good).all()


def test_a_design_without_normal_form_is_refused_where_a_controller_is_built() -> None:
    no_drag = VehicleParams(cd_scale=1e-300)
    for call in (
        lambda: EnvCore(1, design=no_drag),
        lambda: ControllerBank(1, design=no_drag),
    ):
        with pytest.raises(errors.InvalidConfigError, match="`design`: these parameters give no normal form"):
            call()
    with pytest.raises(errors.InvalidConfigError, match="`params`: these parameters give no normal form"):
        flapmav_env.lqi_gains(no_drag)
    with pytest.raises(errors.FlapMAVError, match="no normal form"):
        flapmav_env.fly_missions([{"design": no_drag, "duration_s": 0.01}])


def test_ctrl_c_interrupts_long_batch_steps_missions_and_controller_gaps() -> None:
    """Calls of minutes to hours stop at Ctrl-C with KeyboardInterrupt instead of
    running on: a batch step, advance or recording (65 536 steps per beat for 1e5 to
    1e6 beats) within a piece (~1e7 vehicle-steps); 4000 missions of 120 s (~7 min here) and a single
    1e4-s mission (~17 s) within a wingbeat; a bank of 10 000 controllers across a
    1e4-s gap (~6 min of prefilter steps) within a controller, leaving every
    controller as it was."""
    code = (
        "import sys, time, numpy as np, flapmav_env as f\n"
        "p = f.VehicleParams()\n"
        "b = f.Batch(p, integrator='rk4', steps_per_beat=65536)\n"
        "n = 10_000\n"
        "bank, x, c = f.ControllerBank(n), np.zeros((n, 12)), np.zeros((n, 4))\n"
        "first = bank.act(x, c, np.zeros(n))\n"
        "print('ready', flush=True)\n"
        "t = time.perf_counter()\n"
        "try:\n"
        "    if sys.argv[1] == 'missions':\n"
        "        f.fly_missions([dict(record=False)] * 4000, num_threads=2)\n"
        "    elif sys.argv[1] == 'long_mission':\n"
        "        f.fly_missions([dict(record=False, duration_s=1e4)], num_threads=1)\n"
        "    elif sys.argv[1] == 'bank':\n"
        "        bank.act(x, c, np.full(n, 1e4))\n"
        "    elif sys.argv[1] == 'step':\n"
        "        b.step(1_000_000)\n"
        "    elif sys.argv[1] == 'recorded':\n"
        "        b.step_recorded(100_000, 1)\n"
        "    else:\n"
        "        b.advance(1e4)\n"
        "    print('finished', flush=True)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted after', b.time_s[0], 's of flight', flush=True)\n"
        "    print('wall', time.perf_counter() - t, flush=True)\n"
        "    # An interrupted act changed no controller: the next update is a fresh\n"
        "    # bank's second one.\n"
        "    fresh = f.ControllerBank(n)\n"
        "    fresh.act(x, c, np.zeros(n))\n"
        "    t2 = np.full(n, 0.0041)\n"
        "    print('unchanged', bool((bank.act(x, c, t2) == fresh.act(x, c, t2)).all()), flush=True)\n"
    )
    import signal
    import time

    for how in ("step", "advance", "recorded", "missions", "long_mission", "bank"):
        proc = subprocess.Popen(
            [sys.executable, "-c", code, how], stdout=subprocess.PIPE, text=True, env={**os.environ}
        )
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise AssertionError(f"{how}: Ctrl-C did not stop the call") from None
        assert "interrupted after" in out and "finished" not in out, (how, out)
        assert "unchanged True" in out, (how, out)
        wall = float(out.split("wall")[1].split()[0])
        if how in ("step", "advance", "recorded"):
            assert 0.0 < float(out.split()[2]) < 1e3, (how, out)
        else:
            # (Signalled after 1 s; uninterrupted, each runs for 17 s or more.)
            assert wall < 5.0, (how, out)


def test_a_pitch_through_the_singularity_is_gimbal_lock_in_a_lockstep_batch_too() -> None:
    """θ = 1.4075 rad, q = 400 rad/s, r = 40 rad/s crosses θ = π/2 within the first
    interval and winds φ, ψ round (the wrong attitude `tests/truth_model.rs` explains):
    in a batch of 9 (a lockstep group and one more) that vehicle is flagged
    `gimbal_lock` with its state before the crossing, and the others fly as they do
    alone. A pure pitch-over (no r) flies on through θ = π/2."""
    p = VehicleParams.nominal()
    x0 = np.tile(hover_limit_cycle(p), (9, 1))
    x0[4] = 0.0
    x0[4, 4], x0[4, 10], x0[4, 11] = 1.4075, 400.0, 40.0
    b = Batch(p, num_vehicles=9)
    b.reset(x0)
    b.set_inputs(np.tile(TRIM, (9, 1)))
    b.step(2)
    assert b.divergence_reasons == [None] * 4 + ["gimbal_lock"] + [None] * 4
    np.testing.assert_array_equal(b.states[4], x0[4])
    alone = Batch(p)
    alone.reset(x0[:1])
    alone.set_inputs(TRIM)
    alone.step(2)
    np.testing.assert_array_equal(b.states[0], alone.states[0])
    # The frame split integrates the rotation and flies through.
    flown = {}
    for steps in (None, 4096):  # the default setting and a converged reference
        f = Batch(p, integrator="frame_split", steps_per_beat=steps)
        f.reset(x0[4:5])
        f.set_inputs(TRIM)
        f.step(1)
        assert not f.diverged[0]
        flown[steps] = f.states[0]
    got, ref = flown[None], flown[4096]
    # The same attitude, possibly on the other Euler branch (φ ± π, π − θ, ψ ± π).
    if np.cos(got[4]) * np.cos(ref[4]) < 0:
        got = got.copy()
        got[3:6] = got[3] + np.pi, np.pi - got[4], got[5] + np.pi
    turn = np.angle(np.exp(1j * (got[3:6] - ref[3:6])))  # wrapped to (-π, π]
    assert np.abs(turn).max() < 1e-4  # measured 3e-5 rad
    assert np.abs(got[:3] - ref[:3]).max() < 1e-9  # m (measured 5e-11)
    assert np.abs(got[6:9] - ref[6:9]).max() < 1e-5  # m/s (measured 1e-6)
    assert np.abs(got[9:] - ref[9:]).max() < 0.05  # rad/s of ~400 (measured 0.013)
    pure = np.zeros((1, 12))
    pure[0, 4], pure[0, 10] = 1.4, 400.0
    b1 = Batch(p)
    b1.reset(pure)
    b1.set_inputs(TRIM)
    b1.step(1)
    assert not b1.diverged[0] and b1.states[0, 4] > np.pi / 2


def test_extreme_but_valid_inputs_end_cleanly() -> None:
    """A static audit of the panic and NaN paths (session 25) found valid inputs that hung
    a call with Ctrl-C ignored, NaN gains returned as a result, NaN observations, and
    recorded samples dropped at unequal rates; each now ends cleanly."""
    from flapmav_env import _core

    # A right wing at u -> -1 took 1/(1 + u) beats of work per cycle (forever at
    # -1 + 1e-16): |u| is limited to 0.999.
    b = Batch(VehicleParams.nominal())
    with pytest.raises(errors.InvalidInputError, match=r"`uRW` of vehicle 0 .*allowed \[-0.999, 0.999\]"):
        b.set_inputs(np.array([[-0.9999999999999999, 0.0, 0.5, 0.5, 0.5, 0.5]]))
    b.set_inputs(np.array([[-0.999, 0.999, 0.5, 0.5, 0.5, 0.5]]))
    # Subnormal-scale parameters stalled nalgebra's SVD (GIL held): now a clear refusal.
    code = (
        "from flapmav_env import _core as c, errors\n"
        "p = c.VehicleParams(gravity_m_s2=1e-300, air_density_kg_m3=1e-300, alpha_deg=1e-300,"
        " cd_scale=9.288171111094693e-14)\n"
        "try:\n    c.lqi_gains(p)\nexcept errors.FlapMAVError as e:\n    print(type(e).__name__)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.stdout.strip() == "InvalidConfigError", run.stderr
    # A Riccati solution that overflows was returned as NaN gains: now refused.
    tiny_b5 = VehicleParams(
        alpha_deg=1e-300,
        cd_scale=3.630099941179793e-51,
        root_dx_right_m=-1.0,
        root_dz_right_m=1.0,
        inertia_xx_kg_m2=1.0,
        inertia_zz_kg_m2=5.2260818900809865e-09,
        patch_width_rad=0.7853981633974483,
    )
    with pytest.raises(errors.InvalidParameterError, match="no finite solution"):
        _core.lqi_gains(tiny_b5)
    # A slot lost in its reset's warm-up beat gave NaN observations and then a plain
    # time-up: its first step now terminates it as diverged, with finite observations.
    odd = VehicleParams(
        cl_scale=10.0,
        cd_scale=8.575321809049326e-130,
        chord_m=1.0,
        chord_station_m=0.0149999999,
        body_width_m=1.0,
        root_dx_right_m=1.0,
        root_dx_left_m=1e-300,
        root_dz_left_m=-1.0,
        inertia_yy_kg_m2=1.0,
        patch_width_rad=0.0,
    )
    env = EnvCore(1, design=odd, duration_s=0.05)
    rep = env.reset([0], [odd], np.zeros((1, 12)), [[(0.0, [0.0, 0.0, 0.0, 0.0])]])
    assert rep["termination_reason"] == ["diverged"] and np.isfinite(rep["obs"]).all()
    rep = env.step(np.zeros((1, 6)))
    assert rep["termination_reason"] == ["diverged"] and rep["terminated"][0]
    assert np.isfinite(rep["obs"]).all() and rep["reward"][0] < 0  # the crash penalty
    # Wings at unequal rates: a sample at a wing's snapped stop was dropped (a doubled
    # gap and a NaN at the end on a vehicle that had not diverged).
    p = VehicleParams.nominal()
    b = Batch(p, initial_state=hover_limit_cycle(p))
    b.set_inputs(np.array([[-0.92, 0.85, 0.5, 0.5, 0.5, 0.5]]))
    b.step(1)
    times, states = b.step_recorded(2, 8)
    assert not b.diverged[0] and np.isfinite(states).all()
    period = 2 * np.pi / (p.omega_star_rad_s() * (1 - 0.92))
    np.testing.assert_allclose(np.diff(times[0]), period / 8, rtol=1e-9)
