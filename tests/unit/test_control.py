"""Controllers and their design."""
import control
import numpy as np
import pytest
from scipy import signal

from shakefmu.control.dfcs import DFCS
from shakefmu.control import lti
from shakefmu.control.lti import DiscreteLTI
from shakefmu.design.analytic import nakata_tfs
from shakefmu.design.dfcs import design_dfcs
from shakefmu.errors import ConfigurationError


def test_lti_block_matches_scipy_bilinear():
    num, den = [1.0, 30.0, 2e4], [1.0, 400.0, 9e4]
    f = DiscreteLTI(num, den, 1e-3)
    bz, az = signal.bilinear(num, den, fs=1000.0)
    u = np.random.default_rng(0).standard_normal(500)
    y = np.array([f.step(x) for x in u])
    np.testing.assert_allclose(y, signal.lfilter(bz, az, u), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_the_conversions_an_fmu_makes_are_scipy_signals(seed):
    """tf2ss, both discretizations and the Tustin transform bit for bit; the Bessel low-pass's
    closed-form coefficients to rounding (scipy finds its poles numerically)."""
    rng = np.random.default_rng(seed)
    for _ in range(10):
        k = int(rng.integers(2, 8))
        num = rng.normal(size=int(rng.integers(1, k + 1))) * 10.0 ** rng.uniform(-3, 3)
        den = np.r_[rng.uniform(0.5, 2.0), rng.uniform(0.1, 3.0, size=k - 1)]
        ours, ref = lti.tf2ss(num, den), signal.tf2ss(num, den)
        for x, y in zip(ours, ref):
            assert x.shape == y.shape and np.array_equal(x, y)
        for method in ("zoh", "bilinear"):
            for x, y in zip(lti.cont2discrete(*ref, 5e-4, method=method),
                            signal.cont2discrete(ref, 5e-4, method=method)[:4]):
                assert np.array_equal(x, y), method
        b, a = num[-min(3, num.size):], np.r_[1.0, rng.uniform(10.0, 1e4, size=2)]
        for x, y in zip(lti.bilinear(b, a, 2000.0), signal.bilinear(b, a, fs=2000.0)):
            assert np.array_equal(x, y)
    for n in range(1, 9):
        for wn in (1.0, 2 * np.pi * 50.0, 2 * np.pi * 100.0):
            for x, y in zip(lti.bessel_delay(n, wn), signal.bessel(n, wn, analog=True, norm="delay")):
                np.testing.assert_allclose(x, y, rtol=4e-15, atol=0.0)


def test_lti_rejects_improper_and_unstable():
    with pytest.raises(ConfigurationError, match="improper"):
        DiscreteLTI([1, 0, 0], [1, 1], 1e-3)
    with pytest.raises(ConfigurationError, match="unstable"):
        DiscreteLTI([1], [1, -5], 1e-3)


def test_dfcs_design_margins_and_inverse():
    d = design_dfcs()
    assert d.gm_db == pytest.approx(6.0, abs=0.05)
    assert d.pm_deg > 40.0
    P = nakata_tfs()["xa_u"]
    C = control.tf([d.kp, d.ki], [1, 0])
    Gcl = control.feedback(C * P, 1)
    S = control.tf(d.num, d.den)
    w = 2 * np.pi * np.array([0.5, 2.0, 10.0, 30.0])
    b, a = signal.bessel(4, 2 * np.pi * 100.0, analog=True, norm="delay")
    glp = control.tf(b, a)(1j * w)
    # shaping x closed loop = the low-pass alone: the loop is inverted exactly
    np.testing.assert_allclose(S(1j * w) * Gcl(1j * w), glp, rtol=1e-6)
    # the Bessel low-pass is a near-pure delay of 1/(2 pi 100 Hz) in the band, which the preview returns
    assert d.preview == pytest.approx(1 / (2 * np.pi * 100.0))
    g = glp * np.exp(1j * w * d.preview)
    np.testing.assert_allclose(np.abs(g), 1.0, atol=1e-2)          # droop < 1 % up to 30 Hz
    np.testing.assert_allclose(np.angle(g), 0.0, atol=1e-4)        # and the phase is taken back


def test_dfcs_shaping_inverts_the_loop_through_its_delay():
    """The loop closes through the delay: the shaping times the delayed closed loop, advanced by the
    preview, is the low-pass alone (the preview's delay taken back) to 1e-4 up to 30 Hz. Inverting
    the rational loop alone left 1-3 % at the crossover for a delay of 0.3 ms."""
    td = 3.0e-4
    d = design_dfcs(td=td)
    f = np.array([0.5, 2.0, 5.0, 9.0, 15.0, 30.0])
    s = 2j * np.pi * f
    P = nakata_tfs()["xa_u"]
    L = control.tf([d.kp, d.ki], [1, 0])(s) * P(s) * np.exp(-s * td)
    shaped = control.tf(d.num, d.den)(s) * L / (1 + L) * np.exp(s * d.preview)
    b, a = signal.bessel(4, 2 * np.pi * 100.0, analog=True, norm="delay")
    glp = control.tf(b, a)(s) * np.exp(s / (2 * np.pi * 100.0))
    np.testing.assert_allclose(shaped, glp, rtol=1e-4)
    assert d.preview == pytest.approx(1 / (2 * np.pi * 100.0) + td)
    # the rational loop's inverse is what the fix replaced: it is off by far more
    Lr = control.tf([d.kp, d.ki], [1, 0])(s) * P(s)
    off = (1 + Lr) / Lr * L / (1 + L) * np.exp(s * td)
    assert np.max(np.abs(off - 1)) > 1e-2


def test_dfcs_controller_unit_dc_and_antiwindup():
    d = design_dfcs()
    c = DFCS(5e-4, d.kp, d.ki, 0.0, 200.0, d.num, d.den)
    assert c.shaper.dc_gain() == pytest.approx(1.0, rel=1e-9)
    for _ in range(2000):
        u = c.step(1.0, 0.0)  # huge error: saturates
    assert u == pytest.approx(10.0)
    assert c.integral < 1.0 * 2000 * 5e-4  # the integrator stopped growing while saturated


def test_dfcs_design_sets_its_corner_by_the_bandwidth_not_the_oil_column_peak():
    """Behind the hold of a 0.5 ms control period (0.25 ms), at 6 dB of gain margin, the analytic
    plant's lightly damped oil column lifts the loop above 0 dB again near 39 Hz; the PI corner stays
    a decade below the bandwidth, and the loop is stable."""
    d = design_dfcs(td=2.5e-4)
    assert d.peak is not None and 30.0 < d.peak[0] < 50.0      # the phase-stabilized peak, reported
    assert 5.0 < d.f_c < 15.0 and d.pm_deg > 40.0              # margins at the bandwidth
    assert d.ki / d.kp / (2 * np.pi) < 0.15 * d.f_c            # the corner a decade below it
    L = control.tf([d.kp, d.ki], [1, 0]) * nakata_tfs()["xa_u"] * control.tf(*control.pade(2.5e-4, 3))
    assert np.all(control.feedback(L, 1).poles().real < 0)


def test_dfcs_design_refuses_an_unstable_loop():
    with pytest.raises(ConfigurationError, match="unstable"):
        design_dfcs(gm_db=-3.0)


def test_dfcs_u_lin_is_the_command_before_the_load_pressure_compensation():
    """u_lin, which a compensated identification fits from, is the command the compensation then
    divides by the orifice's flow factor: pushing against the load pressure, the valve opens wider."""
    from shakefmu.control.valve import DeltaPCompensation
    Ps, Pr = 20.7e6, 0.35e6
    plain = DFCS(5e-4, 100.0, 0.0, 0.0, 200.0)
    comp = DFCS(5e-4, 100.0, 0.0, 0.0, 200.0, dp_comp=DeltaPCompensation(Ps, Pr))
    for pL, e in ((4e6, 1e-3), (4e6, -1e-3), (-2e6, 1e-3), (0.0, 1e-3)):
        plain.reset(), comp.reset()
        plain.step(e, 0.0, pL=pL), comp.step(e, 0.0, pL=pL)
        assert plain.u_lin == plain.u == pytest.approx(0.1 * np.sign(e))
        assert comp.u_lin == pytest.approx(plain.u)
        r = pL / (Ps - Pr)
        assert comp.u == pytest.approx(comp.u_lin / np.sqrt(1 - np.sign(e) * r), rel=1e-12)
    state = comp.get_state()
    comp.reset()
    comp.set_state(state)
    assert comp.u_lin == pytest.approx(plain.u)
