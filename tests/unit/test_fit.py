"""Rational fit of the table dynamics against the analytic model (Nakata eqs. 12-13)."""
import numpy as np
import pytest

from shakefmu.design.fit import PlantModel, fit_plant
from shakefmu.errors import ConfigurationError
from shakefmu.models.hydraulics import ActuatorParams
from shakefmu.models.uniaxial import UniaxialParams, nakata_polynomials

TD = 2.5e-4
F = np.arange(0.061, 60.0, 0.061)


def truth(f, td=TD):
    c = nakata_polynomials(ActuatorParams(), UniaxialParams())
    s = 2j * np.pi * np.asarray(f)
    e = np.exp(-s * td)
    return (np.polyval(c["xa_u"][0], s) / np.polyval(c["xa_u"][1], s) * e,
            np.polyval(c["at_u"][0], s) / np.polyval(c["at_u"][1], s) * e, c)


def test_exact_data_recover_the_model():
    hx, ha, c = truth(F)
    m = fit_plant(F, hx, ha, np.full(F.size, 0.99), np.full(F.size, 0.99))
    assert m.td == pytest.approx(TD, rel=1e-6)
    np.testing.assert_allclose(np.sort_complex(np.roots(m.at_den)), np.sort_complex(np.roots(c["at_u"][1])),
                               rtol=1e-6)
    assert m.xa_den[-1] == 0.0 and m.at_num[-1] == 0.0        # the structural roots at s = 0
    assert m.quality["xa"]["mag_max_db"] < 1e-6


def test_noisy_data_fit_the_band():
    hx, ha, _ = truth(F)
    rng = np.random.default_rng(0)
    nx = hx * (1 + 0.01 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    na = ha * (1 + 0.01 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    m = fit_plant(F, nx, na, np.full(F.size, 0.99), np.full(F.size, 0.99))
    f = np.linspace(0.5, 30.0, 60)
    mx, ma = m.frf(f)
    tx, ta, _ = truth(f)
    for mod, tru in ((mx, tx), (ma, ta)):
        assert np.max(np.abs(20 * np.log10(np.abs(mod / tru)))) < 0.1
        assert np.max(np.abs(np.degrees(np.angle(mod / tru)))) < 1.0
    assert np.all(np.roots(m.at_den).real < 0)                  # stable by construction
    assert np.all(np.roots(m.at_num[:-1]).real < 0)             # invertible feed-forward


def test_too_little_coherent_data_is_refused():
    hx, ha, _ = truth(F)
    with pytest.raises(ConfigurationError, match="coherence"):
        fit_plant(F, hx, ha, np.full(F.size, 0.3), np.full(F.size, 0.3))


def test_model_file_round_trip_and_corrupt_file(tmp_path):
    hx, ha, _ = truth(F)
    m = fit_plant(F, hx, ha, np.full(F.size, 0.99), np.full(F.size, 0.99))
    m.noise_xa = 2e-6
    p = tmp_path / "m.json"
    m.save(p)
    m2 = PlantModel.load(p)
    assert m2.at_den == m.at_den and m2.td == m.td and m2.noise_xa == 2e-6
    p.write_text("{not json")
    with pytest.raises(ConfigurationError, match="identified-model"):
        PlantModel.load(p)


def test_an_overflowing_trial_step_is_infinite_not_an_error():
    """The optimizer may try a step whose log-parameters overflow (seen identifying a 400 kg / 5 Hz
    specimen): the polynomial is then infinite, so least_squares shrinks its trust region."""
    from shakefmu.design.fit import _factor_poly
    with np.errstate(over="ignore", invalid="ignore"):
        c = _factor_poly(np.array([800.0, 1.0, 2.0]), 3)
    assert c.shape == (4,) and not np.all(np.isfinite(c))
    np.testing.assert_allclose(_factor_poly(np.log([3.0, 2.0, 5.0]), 3), np.polymul([1, 3, 2], [1, 5]))


def _ratio(m, f):
    hx, ha = m.frf(f)
    return (2j * np.pi * f) ** 2 * hx / ha


def test_the_shared_fit_holds_the_static_ratio_the_free_fit_misses():
    """At rest a_t / (s^2 x_a) is the platform's Z_b / N = 1 (eqs. 12-13); noisy data fitted freely miss
    it by their noise, the shared fit holds it."""
    hx, ha, _ = truth(F)
    rng = np.random.default_rng(3)
    nx = hx * (1 + 0.01 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    na = ha * (1 + 0.01 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    coh = np.full(F.size, 0.99)
    free = fit_plant(F, nx, na, coh, coh, shared=False)
    shared = fit_plant(F, nx, na, coh, coh)
    f = np.array([1e-6, 0.1, 1.0])
    assert abs(_ratio(shared, f[:1])[0] - 1) < 1e-8
    err_free = np.abs(_ratio(free, f) - 1)
    err_shared = np.abs(_ratio(shared, f) - 1)
    assert err_free[1] > 1e-3 and err_shared[1] < err_free[1] / 10
    assert any("static ratio of 1" in n for n in shared.quality["notes"])
    assert not any("static ratio" in n for n in free.quality["notes"])


def _specimen_truth(f, td=TD, ms=250.0, fs=3.0, zeta=0.02):
    """The table with a one-storey specimen, from python-control (an independent state-space form)."""
    import control
    from shakefmu.design.analytic import actuator_ss
    act, p = ActuatorParams(), UniaxialParams()
    ks, cs = ms * (2 * np.pi * fs) ** 2, 2 * zeta * np.sqrt(ms * ms * (2 * np.pi * fs) ** 2)
    # states xt vt xb vb u ud (u: the storey's drift); a_t = (Fa - ct vt + ks u + cs ud) / mt
    A = np.zeros((6, 6))
    B = np.zeros((6, 1))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1, 1], A[1, 4], A[1, 5], B[1, 0] = -p.ct / p.mt, ks / p.mt, cs / p.mt, 1 / p.mt
    A[3, 2], A[3, 3], B[3, 0] = -p.kb / p.mb, -p.cb / p.mb, -1 / p.mb
    A[5], B[5, 0] = -A[1], -B[1, 0]
    A[5, 4] -= ks / ms
    A[5, 5] -= cs / ms
    C = np.array([[1, 0, -1, 0, 0, 0], [0, 1, 0, -1, 0, 0], A[1]])
    plat = control.ss(A, B, C, [[0], [0], [B[1, 0]]], inputs=["Fa"], outputs=["xa", "va", "at"], name="plat")
    a = actuator_ss(act)
    sys_ = control.interconnect([control.ss(a.A, a.B, a.C, a.D, inputs=["u", "va"], outputs=["Fa"], name="act"),
                                 plat], inplist=["u"], outlist=["xa", "at"])
    r = sys_(2j * np.pi * np.asarray(f)) * np.exp(-2j * np.pi * np.asarray(f) * td)
    return r[0, 0], r[1, 0]


def test_the_shared_fit_of_a_table_with_a_specimen_is_its_response():
    """The specimen's zeros are the same in both responses up to the base's compliance, whose share of
    x_a is M(s) s^2 / k_b with M the table's apparent mass: 2e-4 of the response in most of the band,
    2e-3 at the specimen's mode, where M peaks (measured: 0.11 %). The measured responses scatter by
    about 1 % a bin, so the shared form costs nothing there."""
    f = F[F <= 30.0]
    hx, ha = _specimen_truth(f)
    coh = np.full(f.size, 0.99)
    m = fit_plant(f, hx, ha, coh, coh, n_extra=2)
    mx, ma = m.frf(f)
    assert np.max(np.abs(ma / ha - 1)) < 2e-3 and np.max(np.abs(mx / hx - 1)) < 2e-3
    near = (f > 2.5) & (f < 3.5)                                # the specimen's pole and zero pair
    assert np.max(np.abs(ma[near] / ha[near] - 1)) < 3e-3
    assert np.max(np.abs(ma[~near] / ha[~near] - 1)) < 1e-3
    assert abs(_ratio(m, np.array([1e-6]))[0] - 1) < 1e-8


@pytest.mark.parametrize("n_extra", [0, 2])
def test_the_polish_jacobian_is_the_residuals_derivative(monkeypatch, n_extra):
    """The polishes' analytic Jacobians against scipy's central differences of the same residual, at
    every start the fit polishes (the free form's, then the shared form's; bare and with a specimen)."""
    from scipy.optimize._numdiff import approx_derivative
    import shakefmu.design.fit as fit
    checked, polish = [], fit._polish

    def check(fun, x0, td_max, jac, td_min=0.0):
        x = x0.copy()
        x[-1] = min(max(x[-1], 1e-3), td_max * 1e3)  # inside the delay's bounds
        ja, jn = jac(x), approx_derivative(fun, x, method="3-point")
        assert ja.shape == jn.shape
        checked.append(float(np.max(np.max(np.abs(ja - jn), axis=0) / np.max(np.abs(jn), axis=0))))  # per parameter
        return polish(fun, x0, td_max, jac, td_min)

    monkeypatch.setattr(fit, "_polish", check)
    if n_extra:
        f = F[F <= 30.0]
        hx, ha = _specimen_truth(f)
    else:
        f = F
        hx, ha, _ = truth(f)
    rng = np.random.default_rng(5)
    hx = hx * (1 + 0.01 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)))
    coh = np.full(f.size, 0.99)
    fit.fit_plant(f, hx, ha, coh, coh, n_extra=n_extra)
    assert len(checked) == (2 + n_extra) // 2 + 2  # a start per pole pairs left out, and the shared form
    assert max(checked) < 1e-4, checked  # central differences agree to 1e-5; a term 1 % off shows as 1e-2


def test_a_given_delay_is_the_models_and_the_rational_part_takes_the_rest():
    """The delay trades against the poles beyond the band: given, it is the model's. Exact data of a
    0.25 ms loop delay fitted with it given are the plant; with none given (0), the rational part
    takes the delay, and matches the data in the band all the same."""
    f = F[F <= 30.0]
    hx, ha, c = truth(f)
    coh = np.full(f.size, 0.99)
    given = fit_plant(f, hx, ha, coh, coh, td_min=TD, td_max=TD)
    none = fit_plant(f, hx, ha, coh, coh, td_min=0.0, td_max=0.0)
    assert given.td == pytest.approx(TD, abs=1e-9) and none.td == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(np.sort_complex(np.roots(given.at_den)), np.sort_complex(np.roots(c["at_u"][1])),
                               rtol=1e-4)
    for m, tol in ((given, 1e-5), (none, 3e-3)):
        mx, ma = m.frf(f)
        assert np.max(np.abs(mx / hx - 1)) < tol and np.max(np.abs(ma / ha - 1)) < tol, m.td
