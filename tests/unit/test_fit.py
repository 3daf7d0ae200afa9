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
