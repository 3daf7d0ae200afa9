"""ATTC controller and its design, against python-control and the analytic plant."""
import math

import control
import numpy as np
import pytest

from shakefmu.control.attc import ATTC
from shakefmu.studies.direct import simulate_uniaxial
from shakefmu.design.attc import (_zoh_model, controller_frfs, design_attc, kalman_gain, loop_margins,
                                  noise_gain, zoh_plant_frf)
from shakefmu.design.fit import PlantModel
from shakefmu.errors import ConfigurationError
from shakefmu.models.hydraulics import ActuatorParams
from shakefmu.models.uniaxial import UniaxialParams, nakata_polynomials
from shakefmu.signals.reference import TableLimits, make_reference
from shakefmu.signals.test_signals import band_limited_random

DT = 5e-4


def analytic_model(td=DT / 2, noise_xa=2e-6):
    """The exact bare-table model (Nakata eqs. 12-13) as if identified."""
    c = nakata_polynomials(ActuatorParams(), UniaxialParams())
    return PlantModel(xa_num=c["xa_u"][0], xa_den=c["xa_u"][1], at_num=c["at_u"][0], at_den=c["at_u"][1], td=td,
                      noise_xa=noise_xa, noise_at=0.01, dt=DT)


def test_kalman_gain_equals_python_control_dlqe():
    d = design_attc(analytic_model())
    ctl = d.controller()                      # the FMU's filter: scipy's discrete Riccati solver
    A, B, C = _zoh_model(d.xa_num, d.xa_den, DT)
    L, P, _ = control.dlqe(A, B, C, np.array([[d.q_kf]]), np.array([[d.r_kf]]))
    M, _ = kalman_gain(A, B, C, d.q_kf, d.r_kf)
    np.testing.assert_allclose(ctl.kM, M.ravel(), rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(np.asarray(L).ravel(), (A @ M).ravel(), rtol=1e-6, atol=1e-12)


def test_kalman_estimate_is_unbiased_for_the_model():
    """K_xu + K_xx H = H: fed its own model's output, the estimate is that output (eq. 18)."""
    d = design_attc(analytic_model())
    ctl = d.controller()
    f = np.logspace(-1, 2.5, 50)
    k = controller_frfs(ctl, f)
    h = zoh_plant_frf(d.xa_num, d.xa_den, f, DT)
    np.testing.assert_allclose(k["kxu"] + k["kxx"] * h, h, rtol=1e-7)
    # and the measurement path attenuates sensor noise as designed
    A, B, C = _zoh_model(d.xa_num, d.xa_den, DT)
    assert noise_gain(A, C, ctl.kM.reshape(-1, 1)) == pytest.approx(0.1, rel=1e-3)


def test_design_sets_the_drift_loop_and_margins():
    m = analytic_model()
    d = design_attc(m, f_fb=1.0)
    gm, pm, fc = loop_margins(d, m)
    assert fc == pytest.approx(1.0, rel=0.05)      # the loop only holds the centre
    assert gm > 6.0 and pm > 45.0
    assert d.lf_order == 3                           # relative degree of s/H_at (5 - 2)
    assert d.tau == pytest.approx(m.td / 2)
    assert d.preview == pytest.approx(1 / (2 * math.pi * 100.0) + m.td)
    with pytest.raises(ConfigurationError, match="margins"):
        design_attc(m, f_fb=60.0)                    # a loop that fights the feed-forward


def test_a_fit_without_delay_gets_no_intentional_delay():
    """An identification whose fit put the hold into its poles (t_d near 0) still designs: below 1 % of
    a control period there is no G_t (its Tustin pole would sit at z = -1, which the filter refuses)."""
    z = (2e-14 - DT) / (2e-14 + DT)  # the Tustin pole of G_t at tau = 1e-14 s
    assert abs(z) > 1 - 1e-9
    d = design_attc(analytic_model(td=2e-14))
    assert d.tau == 0.0
    assert d.controller().gt.n == 0  # builds, with G_t = 1
    assert design_attc(analytic_model(td=0.02 * DT)).tau == pytest.approx(0.01 * DT)


def test_feed_forward_inverts_the_model_and_feedback_stays_silent():
    """On the linear plant the feed-forward alone tracks; the PD loop adds well under 1 % of the command."""
    m = analytic_model()
    d = design_attc(m)
    ctl = d.controller()
    fs = 2000.0
    acc = band_limited_random(8.0, fs, 0.5, 20.0, 0.5, seed=4)
    ref = make_reference(acc, 1 / fs, pre=0.5, post=0.5, name="random", limits=TableLimits())
    uff, ufb = [], []

    def step(a, v, x, xa):
        u = ctl.step(v, x, xa)
        uff.append(ctl.u_ff)
        ufb.append(ctl.u_fb)
        return u

    o = simulate_uniaxial(step, ref, ref.duration, act=ActuatorParams(linear=True), noise_xa=0.0, noise_at=0.0,
                          preview=d.preview)
    uff, ufb = np.asarray(uff), np.asarray(ufb)
    assert np.sqrt(np.mean(ufb ** 2)) < 0.01 * np.sqrt(np.mean(uff ** 2))
    e = o["at_m"] - o["a_ref"]
    assert np.sqrt(np.mean(e ** 2)) < 0.01 * np.sqrt(np.mean(o["a_ref"] ** 2))


def test_displacement_loop_prevents_drift_under_a_valve_offset():
    """A 20 mV valve null offset the model does not know: without feedback the table wanders off at
    1.7 mm/s; the PD loop holds it at offset / kp."""
    m = analytic_model()
    d = design_attc(m)
    fs = 2000.0
    acc = band_limited_random(6.0, fs, 0.3, 10.0, 1.0, seed=2)
    ref = make_reference(acc, 1 / fs, pre=0.5, post=2.0, name="random", limits=TableLimits())
    offset = 0.02
    ends = {}
    for kp in (0.0, d.kp):
        d.kp = kp
        ctl = d.controller()
        o = simulate_uniaxial(lambda a, v, x, xa: ctl.step(v, x, xa) + offset, ref, ref.duration, preview=d.preview)
        ends[kp] = abs(o["xa"][-1])
    assert ends[d.kp] == pytest.approx(offset / d.kp, rel=0.2)
    assert ends[0.0] > 10e-3


def test_bad_models_are_refused():
    m = analytic_model()
    ok = dict(dt=DT, at_num=m.at_num, at_den=m.at_den, xa_num=m.xa_num, xa_den=m.xa_den)
    with pytest.raises(ConfigurationError, match="root at s = 0"):
        ATTC(**{**ok, "at_num": m.at_num[:-1] + [1.0]})
    with pytest.raises(ConfigurationError, match="root at s = 0"):
        ATTC(**{**ok, "xa_den": m.xa_den[:-1] + [5.0]})
    with pytest.raises(ConfigurationError, match="lf_order"):
        ATTC(**ok, lf_order=2)
    bad = list(np.polymul([1.0, -30.0], [1.0, 0.0]) * m.at_num[0])  # zero at s = +30
    with pytest.raises(ConfigurationError, match="non-minimum phase"):
        ATTC(**{**ok, "at_num": bad})
    with pytest.raises(ConfigurationError, match="tau"):
        ATTC(**ok, tau=-1e-3)
    with pytest.raises(ConfigurationError, match="r_kf"):
        ATTC(**ok, r_kf=0.0)


def test_a_model_with_a_second_pole_at_rest_is_refused_by_name():
    """A fit that traded a mode for a real pole and zero near s = 0 (a 1 Hz specimen's, in a campaign)
    leaves the displacement model two poles at rest: the drift loop's Kalman filter cannot estimate
    from it, and the design says so instead of failing in its arithmetic (a math domain error)."""
    from pathlib import Path
    bad = PlantModel.load(Path(__file__).parents[1] / "data" / "model_two_poles_at_rest.json")
    assert np.sum(np.abs(np.roots(bad.xa_den)) < 1e-6) == 2
    with pytest.raises(ConfigurationError, match="2 poles at rest"):
        design_attc(bad)
    assert design_attc(analytic_model()).q_kf > 0


@pytest.mark.parametrize("lead", [False, True], ids=["plain", "delta-p lead"])
def test_state_round_trip_reproduces_the_output(lead):
    from shakefmu.control.valve import DeltaPCompensation
    d = design_attc(analytic_model())
    ctl = d.controller()
    if lead:  # the pressure lead's filter state travels with the controller's
        ctl.dp_comp = DeltaPCompensation(20.7e6, 0.35e6, dt=DT, valve={"valve_order": 1, "tau": 0.01})
    rng = np.random.default_rng(1)
    x = rng.standard_normal((300, 4)) * [0.1, 0.01, 1e-3, 2e6]
    for r in x[:100]:
        ctl.step(*r)
    s = ctl.get_state()
    first = [ctl.step(*r) for r in x[100:]]
    ctl.set_state(s)
    again = [ctl.step(*r) for r in x[100:]]
    assert first == again
