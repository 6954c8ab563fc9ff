"""Control-design models (Ch. 3–6.2) through the Python API."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from flapmav_env import (
    Batch,
    VehicleParams,
    averaging_constants,
    bessel_integrals,
    control_effectiveness,
    control_jacobian,
    cycle_average,
    errors,
    hover_limit_cycle,
    linear_cdm,
    nonlinear_cdm,
    normal_form,
    output_selection,
    thesis_output_cases,
)

TRIM = np.array([0.0, 0.0, 0.5, 0.5, 0.5, 0.5])


def test_constants_to_printed_digits(vectors: dict[str, Any]) -> None:
    c = averaging_constants()
    assert (round(c["k1"], 4), round(c["d1"], 4), round(c["f1"], 4), round(c["g1"], 4)) == (
        0.3201,
        1.5222,
        -0.1923,
        1.4741,
    )
    for k in ("k1", "d1", "f1", "g1"):
        assert c[k] == pytest.approx(vectors["constants"][k], rel=1e-12)
    b = bessel_integrals(0.5)
    assert b["I5"] == pytest.approx(c["d1"], rel=1e-15)


@pytest.mark.parametrize("a", [0.0, 0.2, 0.5, 0.9, 1.0])
def test_bessel_integrals_equal_quadrature_of_their_definitions(a: float) -> None:
    """Eq. (3.8): I4 = ∫_0^{π/2}, I5 = ∫_{π/2}^{3π/2}, I6 = ∫_{3π/2}^{2π} of cos²λ cos(a sin λ) dλ,
    I46 = I4 + I6; Eq. (4.9): dI5/da = −∫_{π/2}^{3π/2} cos²λ sin λ sin(a sin λ) dλ; I1 = ∫_0^{π/2}
    cos²λ sin(a sin λ) dλ. The binding returns one function for I5 and I46, so each is checked
    against its own defining integral, independently of the Bessel closed forms."""
    from scipy.integrate import quad

    def integral(f: Any, lo: float, hi: float) -> float:
        val, err = quad(f, lo, hi, epsabs=1e-15, epsrel=1e-13, limit=200)
        assert err < 1e-12
        return float(val)

    pi = np.pi
    cos_cos = lambda lam: np.cos(lam) ** 2 * np.cos(a * np.sin(lam))  # noqa: E731
    i4 = integral(cos_cos, 0.0, pi / 2)
    i5 = integral(cos_cos, pi / 2, 3 * pi / 2)
    i6 = integral(cos_cos, 3 * pi / 2, 2 * pi)
    di5 = -integral(lambda lam: np.cos(lam) ** 2 * np.sin(lam) * np.sin(a * np.sin(lam)), pi / 2, 3 * pi / 2)
    i1 = integral(lambda lam: np.cos(lam) ** 2 * np.sin(a * np.sin(lam)), 0.0, pi / 2)
    b = bessel_integrals(a)
    assert b["I46"] == pytest.approx(i4 + i6, rel=1e-10)
    assert b["I5"] == pytest.approx(i5, rel=1e-10)
    assert b["dI5_da"] == pytest.approx(di5, rel=1e-10, abs=1e-15)
    assert b["I1"] == pytest.approx(i1, rel=1e-10, abs=1e-15)


def test_closed_forms_equal_numerical_average_at_eps_zero() -> None:
    p = VehicleParams(patch_width_rad=0.0)
    rng = np.random.default_rng(5)
    for _ in range(10):
        a1, a2 = rng.uniform(0.3, 0.7, 2)
        u = rng.uniform(-0.1, 0.1)
        for wing in ("right", "left"):
            num = cycle_average(p, wing, a1, a2, u, 1514.0, method="numeric")
            cf = cycle_average(p, wing, a1, a2, u, 1514.0, method="closed_form")
            scale = np.abs(num).copy()
            scale[1] = abs(num[0])  # Fy is exactly 0 in closed form
            assert np.all(np.abs(num - cf) <= 1e-12 * scale)  # measured ≤ 1.1e-13


def test_b_a_rank_finite_differences_and_reference(vectors: dict[str, Any]) -> None:
    p = VehicleParams.nominal()
    ba = control_effectiveness(p)
    want = np.array(vectors["constants"]["B_A"])
    row_scale = np.abs(want).max(axis=1, keepdims=True) + 1e-300
    assert np.all(np.abs(ba - want) <= 1e-12 * row_scale)
    sv = np.linalg.svd(ba, compute_uv=False)
    assert np.linalg.matrix_rank(ba, tol=1e-12 * sv[0]) == 4
    # Jacobian off hover agrees with finite differences of the closed forms.
    u0 = np.array([0.03, -0.02, 0.55, 0.45, 0.48, 0.52])
    jac = control_jacobian(p, u0)
    w = p.omega_star_rad_s()

    def loads(u: np.ndarray) -> np.ndarray:
        r = cycle_average(p, "right", u[2], u[4], u[0], w, method="closed_form")
        left = cycle_average(p, "left", u[3], u[5], u[1], w, method="closed_form")
        return r + left

    h = 1e-6
    fd = np.column_stack([(loads(u0 + h * e) - loads(u0 - h * e)) / (2 * h) for e in np.eye(6)])
    scale = np.abs(jac).max(axis=1, keepdims=True) + 1e-300
    assert np.all(np.abs(fd - jac) <= 1e-8 * scale)  # central differences: measured 1.2e-10


def test_phase_rate_makes_fz_mx_my_only_with_an_amplitude_split() -> None:
    """Sec. 3.1.4-3.1.5's "either u or the amplitudes" needs a1 != a2: the Fz, Mx, My terms are
    W^2 x (a1^2 - a2^2 terms), zero for any u at a1 = a2 (docs/model.md, Ch. 4)."""
    p = VehicleParams.nominal()
    even = control_jacobian(p, np.array([0.1, 0.0, 0.5, 0.5, 0.5, 0.5]))
    assert np.all(np.abs(even[2:5, 0]) <= 1e-12 * np.abs(even[:, 0]).max())
    # With a split, every load of a wing scales as (1 + u)^2 (Eq. 3.24-3.47), so its
    # u-derivative is 2 L(u) / (1 + u): nonzero Fz, Mx, My, for any u.
    w = p.omega_star_rad_s()
    for u in (-0.05, 0.0, 0.1, 0.3):
        split = control_jacobian(p, np.array([u, 0.0, 0.55, 0.5, 0.45, 0.5]))
        right = cycle_average(p, "right", 0.55, 0.45, u, w, method="closed_form")
        tol = 1e-12 * np.abs(right).max()
        np.testing.assert_allclose(split[:, 0], 2 * right / (1 + u), rtol=1e-12, atol=tol)
        assert np.all(np.abs(split[2:5, 0]) > 1e-3 * np.abs(split[:, 0]).max())


def test_linear_cdm_is_jacobian_of_nonlinear_cdm() -> None:
    p = VehicleParams.perturbed()
    a, b = linear_cdm(p)
    assert a.shape == (12, 12) and b.shape == (12, 6)
    x0 = np.zeros(12)
    h = 1e-6
    ja = np.column_stack(
        [(nonlinear_cdm(p, h * e, TRIM) - nonlinear_cdm(p, -h * e, TRIM)) / (2 * h) for e in np.eye(12)]
    )
    jb = np.column_stack(
        [
            (nonlinear_cdm(p, x0, TRIM + h * e) - nonlinear_cdm(p, x0, TRIM - h * e)) / (2 * h)
            for e in np.eye(6)
        ]
    )
    np.testing.assert_allclose(ja, a, atol=1e-9)  # measured 1.6e-12
    scale = np.abs(b).max(axis=1, keepdims=True) + 1e-300
    assert np.all(np.abs(jb - b) <= 1e-8 * scale)  # measured 1.1e-10


def test_output_selection_table() -> None:
    p = VehicleParams.nominal()
    table = {tuple(c): output_selection(p, c) for c in thesis_output_cases()}
    case1 = table[("x", "y", "z", "phi")]
    assert case1["relative_degrees"] == [2, 4, 2, 2] and case1["rank"] == 4 and case1["internal_dim"] == 2
    case4 = table[("x", "phi", "theta", "psi")]
    assert case4["rank"] == 4 and case4["internal_dim"] == 4
    for c in [
        ("x", "y", "z", "theta"),
        ("x", "y", "z", "psi"),
        ("y", "phi", "theta", "psi"),
        ("z", "phi", "theta", "psi"),
    ]:
        assert table[c]["rank"] == 3 and table[c]["internal_dim"] is None
    with pytest.raises(errors.InvalidConfigError, match="unknown output"):
        output_selection(p, ["x", "y", "z", "alpha"])


def test_normal_form_numbers(vectors: dict[str, Any]) -> None:
    nf = normal_form(VehicleParams.nominal())
    assert nf["b5"] == pytest.approx(vectors["constants"]["b5"], rel=1e-12)  # 77.3034 (Eq. 6.14)
    np.testing.assert_allclose(nf["products"][:4], np.eye(4), atol=1e-10)
    np.testing.assert_allclose(nf["products"][4], [0, 0, nf["b5"], 0], atol=1e-9 * nf["b5"])
    assert np.abs(nf["G1"] @ nf["G2"]).max() < 1e-12 * np.abs(nf["G1"]).max()
    np.testing.assert_allclose(nf["G1"] @ nf["G1_pinv"], np.eye(4), atol=1e-10)
    eig = sorted(e[0] for e in nf["zero_eigenvalues"])
    assert [round(e, 4) for e in eig] == [-27.5521, 27.5521]


def test_default_pitch_inertia_reproduces_the_printed_b5_and_model_notes_value_does_not() -> None:
    """b5 = 77.3034 (Eq. 6.14) is the datum that fixes J_yy. The default J_yy = 7.483611e-9 gives it
    to its printed 4 decimals; model-notes' rounded J_yy = 7.48355e-9 gives 77.3040 (b5 ∝ 1/J_yy)."""
    s_z, s_y = 9e-5 * 0.003**2 / 12, 9e-5 * 0.008**2 / 12  # the box's second moments (docs/model.md)
    p = VehicleParams.nominal()
    assert p.inertia_zz_kg_m2 == pytest.approx(p.inertia_yy_kg_m2 - s_z + s_y, rel=1e-12)
    assert round(normal_form(p)["b5"], 4) == 77.3034
    notes = VehicleParams(inertia_yy_kg_m2=7.48355e-9, inertia_zz_kg_m2=7.89605e-9)
    assert normal_form(notes)["b5"] == pytest.approx(77.3040, abs=5e-5)
    # model-notes also says a uniform 14 x 8 x 3 mm box (J_yy = 1.54e-9) would make b5 negative:
    # b5's sign does not depend on J_yy (box: +376); Table 7.1's root dx = +2 mm read literally does.
    box = VehicleParams(inertia_yy_kg_m2=9e-5 * (0.014**2 + 0.003**2) / 12)
    assert normal_form(box)["b5"] == pytest.approx(376.27, abs=0.01)
    literal = VehicleParams(root_dx_right_m=0.002, root_dx_left_m=0.002)
    assert normal_form(literal)["b5"] == pytest.approx(-6.88, abs=0.01)


def test_averaged_fidelity_runs_side_by_side_with_truth() -> None:
    p = VehicleParams(patch_width_rad=0.0)
    truth = Batch(p, initial_state=hover_limit_cycle(p))
    avg = Batch(p, fidelity="averaged")
    inputs = np.array([[0.0, 0.0, 0.51, 0.51, 0.51, 0.51]])
    for b in (truth, avg):
        b.set_inputs(inputs)
    gaps = []
    for beat in range(120):  # half a second
        truth.step(1)
        avg.step(1)
        # A diverged vehicle (or one with no completed beat) has a NaN last_beat_mean, and
        # Python's max() silently drops NaN: check divergence and finiteness every beat.
        assert not truth.diverged[0] and not avg.diverged[0], (beat, truth.divergence_reasons)
        t_mean, a_mean = truth.last_beat_mean[0, :3], avg.last_beat_mean[0, :3]
        assert np.all(np.isfinite(t_mean)) and np.all(np.isfinite(a_mean)), (beat, t_mean, a_mean)
        gaps.append(float(np.linalg.norm(t_mean - a_mean)))
    worst = float(np.max(gaps))  # np.max propagates NaN (unlike max())
    assert np.isfinite(worst)
    # The truth model starts on the trim orbit, not the orbit of these inputs, so it
    # picks up a small pitch drift; still within a few millimetres after 0.5 s (2.93 mm measured).
    assert 0.0 < worst < 5e-3
    assert truth.time_s[0] == pytest.approx(avg.time_s[0], rel=1e-12)
    assert avg.fidelity == "averaged"
