"""Plant models against independent references (linearization, analytic transfer functions)."""
import math

import control
import numpy as np
import pytest

from shakefmu.design.analytic import linear_ss, nakata_tfs, oil_column_mode
from shakefmu.errors import ConfigurationError
from shakefmu.models.hydraulics import ActuatorParams, EndStop, HydraulicActuator
from shakefmu.models.specimen import ShearBuilding, SpecimenParams
from shakefmu.models.uniaxial import UniaxialParams, UniaxialPlatform


def test_default_plant_matches_design_numbers():
    a, p = ActuatorParams(), UniaxialParams()
    assert a.Vt == pytest.approx(2.9e-4, rel=0.01)          # docs/design.md section 5: Vt ~ 2.9e-4 m3
    assert a.F_max == pytest.approx(27e3, rel=0.02)         # 27 kN actuator
    f, z = oil_column_mode(linear_ss(a, p))
    assert 38.0 < f < 42.0 and 0.035 < z < 0.05            # "about 40 Hz, about 4 % damping"


def test_nakata_eq12_13_equal_state_space():
    """Closed form (eqs. 12-13, generalized by ct) and the block state-space model agree."""
    for ct in (0.0, 500.0):
        for order in (1, 2):
            a, p = ActuatorParams(valve_order=order), UniaxialParams(ct=ct)
            tf = nakata_tfs(a, p)
            ss = linear_ss(a, p)
            w = 2 * np.pi * np.logspace(-1, 2, 40)
            for i, key in enumerate(("xa_u", "at_u")):
                h1 = tf[key](1j * w)
                h2 = np.array([control.evalfr(ss[i, 0], 1j * x) for x in w])
                np.testing.assert_allclose(h1, h2, rtol=1e-8)


def test_nakata_eq12_paper_form_when_ct_zero():
    """With ct = 0 the generalized polynomial is exactly D-bar of eq. 14."""
    a, p = ActuatorParams(), UniaxialParams(ct=0.0)
    P = np.poly1d
    s = P([1, 0])
    Zb = P([p.mb, p.cb, p.kb])
    Dbar = p.mt * s * P([a.k1, a.ke]) * Zb + a.A * (P([p.mt + p.mb, p.cb, p.kb]))
    np.testing.assert_allclose(nakata_tfs(a, p)["D"].coeffs, Dbar.coeffs, rtol=1e-12)


def test_nonlinear_actuator_linearizes_to_linear_mode():
    """Small valve steps: the nonlinear orifice/two-chamber model tracks the linear model."""
    lin = HydraulicActuator(ActuatorParams(linear=True))
    non = HydraulicActuator(ActuatorParams(linear=False))
    h = 5e-4
    for k in range(400):
        u = 0.001 * math.sin(2 * math.pi * 5 * k * h)
        va = 1e-5 * math.cos(2 * math.pi * 3 * k * h)
        lin.step(h, u, 0.0, va)
        non.step(h, u, 0.0, va)
    assert abs(lin.force) > 10.0
    # the orifice's flow-pressure slope grows with the load pressure (0.2 % of supply here)
    assert non.force == pytest.approx(lin.force, rel=1e-3)


def test_nonlinear_flow_saturates_with_load_pressure():
    """Blocked piston: pressure builds towards supply, never beyond (orifice physics)."""
    act = HydraulicActuator(ActuatorParams(Cl=0.0))  # no leakage: stall force exactly A (Ps - Pr)
    for _ in range(4000):
        act.step(5e-4, 10.0, 0.0, 0.0)
    assert act.p1 < act.p.Ps + 1.0 and act.p2 > act.p.Pr - 1.0
    assert act.force == pytest.approx(act.p.F_max, rel=1e-4)


def test_actuator_rejects_non_physical():
    for kw in ({"beta": 0.0}, {"A": -1.0}, {"tau": float("nan")}, {"valve_order": 3}, {"Pr": 30e6}):
        with pytest.raises(ConfigurationError):
            HydraulicActuator(ActuatorParams(**kw))
    with pytest.raises(ConfigurationError, match="mt"):
        UniaxialPlatform(UniaxialParams(mt=0.0))
    with pytest.raises(ConfigurationError, match="cb"):
        UniaxialPlatform(UniaxialParams(cb=-1.0))


def test_platform_rk4_matches_exact_zoh():
    p = UniaxialParams()
    plat = UniaxialPlatform(p)
    from shakefmu.design.analytic import platform_ss
    ss = platform_ss(p)
    d = control.sample_system(ss, 5e-4, "zoh")
    x = np.zeros(4)
    for k in range(200):
        F = 1000.0 * math.sin(2 * math.pi * 8 * k * 5e-4)
        x = d.A @ x + d.B[:, 0] * F
        plat.step(5e-4, F)
    # RK4 at h/5 against the exact discretization
    np.testing.assert_allclose([plat.xt, plat.vt, plat.xb, plat.vb], x, rtol=1e-5, atol=1e-12)


def test_end_stop_contains_the_table():
    """Full valve into the stop: contact force appears, displacement stays near the stroke end."""
    plat = UniaxialPlatform(UniaxialParams())
    act = HydraulicActuator(ActuatorParams())
    h = 5e-4
    for _ in range(4000):
        plat.step(h, act.force)
        act.step(h, 10.0, plat.xa, plat.va)
    assert plat.stop_hits >= 1
    assert 0.076 < plat.xa < 0.076 + 0.002
    assert EndStop(0.076).force(0.08, 0.0) < 0 < EndStop(0.076).force(-0.08, 0.0)


def test_specimen_static_and_frequency():
    sp = SpecimenParams.single(250.0, 3.0, 0.02)
    b = ShearBuilding(sp)
    for _ in range(40000):  # long constant acceleration: static base shear = -m a
        b.step(5e-4, 1.0)
    assert b.base_shear == pytest.approx(-250.0, rel=1e-3)
    w = np.abs(np.linalg.eigvals(b.Ac))
    assert w[0] / (2 * np.pi) == pytest.approx(3.0, rel=1e-3)
    with pytest.raises(ConfigurationError, match=r"m\[1\]"):
        ShearBuilding(SpecimenParams(m=[0.0], k=[1.0], c=[0.0]))


@pytest.mark.parametrize("linear", [False, True])
@pytest.mark.parametrize("pL0", [6.1e5, -2.0e6])
def test_a_preloaded_actuator_rests_with_the_spool_open_that_holds_its_load(linear, pL0):
    """A preloaded actuator starts at the spool opening whose flow makes up the leakage, so with that
    command and the piston held it keeps its load pressure; started closed it would lose it."""
    p = ActuatorParams(pL0=pL0, Cl=2e-11, valve_order=2, f_v=120.0, linear=linear)
    a = HydraulicActuator(p)
    x0 = a.rest_opening
    assert a.xv == x0 and x0 * pL0 > 0
    for _ in range(400):  # 0.1 s
        a.step(2.5e-4, x0, 0.0, 0.0)
    assert a.load_pressure == pytest.approx(pL0, rel=1e-9) and a.xv == pytest.approx(x0, rel=1e-12)
    closed = HydraulicActuator(p)
    closed.xv = 0.0
    for _ in range(40):  # 10 ms with the spool held closed
        closed.step(2.5e-4, 0.0, 0.0, 0.0)
    assert abs(closed.load_pressure - pL0) > 0.05 * abs(pL0)
    assert HydraulicActuator(ActuatorParams(linear=linear)).rest_opening == 0.0  # no preload: closed


# -- sensor noise: drawn in blocks, the sequence and state of one draw per sample ---------------------
def _one_by_one(seed, n, rms, shape=()):
    g = np.random.Generator(np.random.PCG64(seed))
    return [rms * (float(g.standard_normal()) if not shape else g.standard_normal(shape)) for _ in range(n)]


def test_sensor_noise_is_the_sequence_of_one_draw_per_sample():
    from shakefmu.models.sensors import BLOCK, Sensor, SensorBank
    n = 2 * BLOCK + 37  # across block ends
    s = Sensor(0.01, 0.0, 3)
    assert [s.sample() for _ in range(n)] == _one_by_one(3, n, 0.01)
    b = SensorBank(8, 0.02, 0.0, 4)
    got = np.array([b.sample().copy() for _ in range(n)])
    assert np.array_equal(got, np.array(_one_by_one(4, n, 0.02, (8,))))


@pytest.mark.parametrize("taken", [0, 1, 700, 1024, 1500])
def test_sensor_state_restores_mid_block(taken):
    import copy
    from shakefmu.models.sensors import Sensor, SensorBank
    for make in (lambda: Sensor(0.01, 0.0, 5), lambda: SensorBank(8, 0.01, 0.0, 5)):
        s = make()
        for _ in range(taken):
            s.sample()
        st = copy.deepcopy(s.get_state())
        ahead = [np.copy(s.sample()) for _ in range(900)]
        other = make()
        other.set_state(st)
        assert all(np.array_equal(x, np.copy(other.sample())) for x in ahead)


def test_reference_lookup_follows_in_place_scaling_and_copies():
    import copy
    import pickle
    from shakefmu.signals.reference import Reference
    rng = np.random.default_rng(0)
    r = Reference(2000.0, rng.standard_normal(100), rng.standard_normal(100), rng.standard_normal(100))
    t = 0.01234
    i, f = int(t * 2000.0), t * 2000.0 - int(t * 2000.0)
    want = lambda x: float(x[i] + f * (x[i + 1] - x[i]))  # noqa: E731
    assert r.at(t) == (want(r.acc), want(r.vel), want(r.disp))
    r.acc *= 2.0  # after a first lookup
    assert r.at(t)[0] == want(r.acc)
    assert copy.deepcopy(r).at(t) == pickle.loads(pickle.dumps(r)).at(t) == r.at(t)
    assert r.at(-1.0) == r.at(1.0) == (0.0, 0.0, 0.0)
