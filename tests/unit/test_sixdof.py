"""6-DOF table: kinematics, rigid-body dynamics, the modal model, ADC and TVC, against independent
references (finite differences, conservation laws, scipy discretizations, the linear model)."""
import math

import numpy as np
import pytest
from scipy import signal

from shakefmu.control.lti import BiquadBank
from shakefmu.control.sixdof import ADC, TVC, SixDofModel
from shakefmu.studies.direct import simulate_sixdof
from shakefmu.design.sixdof import blend_crossover, closed_loop_frf, design_adc, design_tvc, plant_frf
from shakefmu.errors import ConfigurationError
from shakefmu.models.hydraulics import HydraulicActuator
from shakefmu.models.sensors import NOISE_A, NOISE_X
from shakefmu.models.sixdof import (Geometry, SixDofParams, SixDofPlatform, actuator_params, euler_rate_matrix,
                                    rotation)

DT = 5e-4


@pytest.fixture(scope="module")
def model():
    return SixDofModel(SixDofParams(), actuator_params())


def _poses(n, seed=3):
    rng = np.random.default_rng(seed)
    return [np.concatenate([rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.03, 0.03, 3)]) for _ in range(n)]


def test_forward_kinematics_inverts_inverse_kinematics():
    geo = Geometry(SixDofParams())
    for q in _poses(20):
        np.testing.assert_allclose(geo.forward(geo.lengths(q)), q, atol=1e-12)


def test_jacobian_equals_finite_differences_of_the_lengths():
    """l_dot = J(q) [v, omega] with omega = E(eta) eta_dot, against central differences of l(q)."""
    geo = Geometry(SixDofParams())
    rng = np.random.default_rng(5)
    for q in _poses(5):
        qd = rng.standard_normal(6)
        h = 1e-6
        fd = (geo.lengths(q + h * qd) - geo.lengths(q - h * qd)) / (2 * h)
        w = euler_rate_matrix(q[3:]) @ qd[3:]
        np.testing.assert_allclose(geo.jacobian(q) @ np.concatenate([qd[:3], w]), fd, rtol=1e-7, atol=1e-9)


def test_platform_actuator_rates_match_jacobian():
    """The platform's own velocity kinematics (n . (v + omega x r)) and J agree at a tilted pose."""
    p = SixDofPlatform(SixDofParams())
    q = _poses(1, seed=9)[0]
    x = np.concatenate([q, [0.1, -0.2, 0.05], [0.3, -0.1, 0.2]])
    p.set_state({"x": x.tolist(), "hits": 0, "contact": False})
    o = p.outputs(np.zeros(8))
    np.testing.assert_allclose(o["va"], p.geo.jacobian(q) @ x[6:], rtol=1e-12)
    np.testing.assert_allclose(o["xa"], p.geo.lengths(q) - p.geo.l0, atol=1e-15)


def test_static_forces_hold_the_table_at_rest():
    p = SixDofPlatform(SixDofParams())
    F = p.static_forces()
    assert np.all(np.abs(p.outputs(F)["qdd"]) < 1e-9)
    for _ in range(400):
        p.step(2.5e-4, F)
    assert np.max(np.abs(p.x)) < 1e-12
    # the verticals carry the weight: their axial forces sum to m g
    assert np.sum(F[4:]) == pytest.approx(SixDofParams().mass * SixDofParams().g, rel=0.02)


def test_free_fall_without_actuator_forces():
    p = SixDofPlatform(SixDofParams())
    o = p.outputs(np.zeros(8))
    np.testing.assert_allclose(o["qdd"], [0, 0, -p.p.g, 0, 0, 0], atol=1e-12)
    t = 0.05
    for _ in range(200):
        p.step(t / 200, np.zeros(8))
    assert p.x[2] == pytest.approx(-0.5 * p.p.g * t * t, rel=1e-9)


def test_torque_free_body_conserves_angular_momentum_and_energy():
    """No gravity, no force: Euler's equations with gyroscopic terms keep L (world) and T."""
    par = SixDofParams(g=0.0)
    p = SixDofPlatform(par)
    c = par.cog
    w0 = np.array([0.3, -0.2, 0.4])
    v0 = -np.cross(w0, c)  # centre of gravity at rest: pure rotation about it
    p.set_state({"x": np.concatenate([np.zeros(6), v0, w0]).tolist(), "hits": 0, "contact": False})

    def invariants():
        R = rotation(p.x[3:6])
        Iw = R @ par.inertia_cog @ R.T
        w = p.x[9:12]
        return Iw @ w, 0.5 * w @ Iw @ w
    L0, T0 = invariants()
    for _ in range(800):
        p.step(2.5e-4, np.zeros(8))
    L1, T1 = invariants()
    assert np.linalg.norm(p.x[9:12] - w0) > 1e-3  # the gyroscopic terms did turn omega
    np.testing.assert_allclose(L1, L0, rtol=1e-6, atol=1e-9)
    assert T1 == pytest.approx(T0, rel=1e-6)


def test_task_inertia_is_what_the_platform_integrates():
    """M_t^-1 J^T dF (the controllers' model) equals the platform's response to a force change."""
    par = SixDofParams()
    p = SixDofPlatform(par)
    F0 = p.static_forces()
    dF = np.random.default_rng(2).standard_normal(8) * 100.0
    qdd = p.outputs(F0 + dF)["qdd"]
    J = p.geo.jacobian(np.zeros(6))
    np.testing.assert_allclose(qdd, np.linalg.solve(par.task_inertia(), J.T @ dF), rtol=1e-9, atol=1e-12)


def test_geometry_parameters_are_validated():
    with pytest.raises(ConfigurationError, match="I_load"):
        SixDofParams(I_load=[1.0, 1.0, 5.0]).validate()
    with pytest.raises(ConfigurationError, match="rank"):
        SixDofParams(bz=[0.0] * 8, uz=[0.0] * 8, bx=[0.585] * 8, ux=[0.585] * 8,
                     by=[0.385 - 1.0] * 8, uy=[0.385] * 8).validate()
    with pytest.raises(ConfigurationError, match="ux"):
        SixDofParams(ux=[0.1] * 7).validate()


def test_preloaded_actuator_starts_at_its_load_pressure():
    a = actuator_params(pL0=6.0e5)
    act = HydraulicActuator(a)
    assert act.load_pressure == pytest.approx(6.0e5)
    assert act.force == pytest.approx(6.0e5 * a.A)
    with pytest.raises(ConfigurationError, match="pL0"):
        actuator_params(pL0=1.0e7).validate()


def test_modal_matrix_diagonalizes_the_model(model):
    """P^-1 M_t^-1 J^T J P = diag(lambda) (ADC eqs. 14-16); the modes are the oil-column modes."""
    m = model
    D = m.Pinv @ np.linalg.solve(m.Mt, m.J.T @ m.J) @ m.P
    np.testing.assert_allclose(D, np.diag(m.lam), atol=1e-9 * np.max(m.lam))
    f = m.modal_frequencies()
    assert np.all(np.diff(f) >= 0) and 40.0 < f[0] < f[-1] < 80.0


@pytest.mark.parametrize("differ", [False, True], ids=["equal actuators", "each actuator its own"])
def test_plant_model_matches_a_linearization_of_platform_and_actuators(model, differ):
    """plant_frf (ADC eq. 13, and its per-actuator form for a plant with model errors) against a
    finite-difference linearization of the nonlinear models."""
    par = SixDofParams(g=0.0)
    rng = np.random.default_rng(5)
    base = dict(linear=True)
    if differ:  # valve gain, bulk modulus and valve bandwidth of every actuator its own
        acts_p = [actuator_params(**base, Q_rated=5e-4 * rng.uniform(0.8, 1.2), beta=0.7e9 * rng.uniform(0.8, 1.2),
                                  f_v=120.0 * rng.uniform(0.9, 1.1)) for _ in range(8)]
    else:
        acts_p = [actuator_params(**base)] * 8
    p = SixDofPlatform(par)
    acts = [HydraulicActuator(a) for a in acts_p]
    A_pist = acts_p[0].A

    def f(X, u):
        dx, xa, va = p.derivative(X[:12], A_pist * (X[14::4] - X[15::4]))
        out = [dx]
        for i, a in enumerate(acts):
            out.append(np.array(a.derivative(*X[12 + 4 * i:16 + 4 * i], u[i], xa[i], va[i])))
        return np.concatenate(out)
    X0 = np.zeros(44)
    X0[14::4] = X0[15::4] = 0.5 * (acts_p[0].Ps + acts_p[0].Pr)
    def jac(fun, x0):
        h = 1e-6 * np.maximum(1.0, np.abs(x0))  # pressures are ~5e6 Pa
        return np.array([(fun(x0 + hk * e) - fun(x0 - hk * e)) / (2 * hk) for hk, e in zip(h, np.eye(x0.size))]).T
    A = jac(lambda X: f(X, np.zeros(8)), X0)
    B = jac(lambda u: f(X0, u), np.zeros(8))
    fr = np.array([5.0, 30.0, 50.0, 70.0])
    H = plant_frf(SixDofModel(par, acts_p[0]), fr, 0.0, acts_p if differ else None)
    for k, fk in enumerate(fr):
        s = 2j * np.pi * fk
        G = np.linalg.solve(s * np.eye(44) - A, B)[:6]  # pose q
        np.testing.assert_allclose(G, H[k], rtol=1e-5, atol=1e-5 * np.max(np.abs(H[k])))
    if not differ:  # the per-actuator form with eight equal actuators is eq. 13 itself
        np.testing.assert_allclose(plant_frf(model, fr, DT, [model.act] * 8), plant_frf(model, fr, DT),
                                   rtol=1e-12, atol=1e-12 * np.max(np.abs(H)))


def test_model_errors_break_the_linear_decoupling_that_adc_builds_on(model):
    """A design kept nominal: on its own model ADC decouples exactly; a heavier payload, or valves of
    unequal gain, bring back rotation-from-translation coupling (the robustness campaign's subject)."""
    from dataclasses import replace
    d = design_adc(model, DT)
    f = np.linspace(1.0, 50.0, 99)

    def rot_from_trans(H):
        return max(float(np.max(np.abs(H[:, i, j]))) for i in (3, 4, 5) for j in (0, 1, 2))
    nominal = rot_from_trans(closed_loop_frf(model, f, DT, adc=d))
    heavy = SixDofModel(replace(SixDofParams(), m_load=217.5), actuator_params())
    valves = [actuator_params(Q_rated=5e-4 * (1.2 if i in (0, 5) else 1.0)) for i in range(8)]
    payload = rot_from_trans(closed_loop_frf(model, f, DT, adc=d, plant=heavy))
    uneven = rot_from_trans(closed_loop_frf(model, f, DT, adc=d, acts=valves))
    assert nominal < 1e-9
    assert payload > 0.3 and uneven > 1e-3  # [rad/s2 per m/s2]
    # the plant argument is the plant: the same model passed as plant changes nothing
    np.testing.assert_allclose(closed_loop_frf(model, f, DT, adc=d, plant=model), closed_loop_frf(model, f, DT, adc=d))


def test_mimo_h1_recovers_a_known_multi_input_system():
    """Three uncorrelated inputs, two outputs through known filters: the multiple-input H1 estimate
    equals each filter's response (scipy freqz) and the multiple coherence is near 1."""
    from shakefmu.studies.sixdof_frf import mimo_h1
    rng = np.random.default_rng(0)
    fs, n = 1000.0, 2 ** 17
    x = rng.standard_normal((3, n))
    filt = [[signal.butter(2, 40.0 + 30 * i + 10 * j, fs=fs) for j in range(3)] for i in range(2)]
    gain = np.array([[1.0, 0.3, 0.1], [0.5, 1.0, 0.2]])
    y = np.array([sum(gain[i, j] * signal.lfilter(*filt[i][j], x[j]) for j in range(3)) for i in range(2)])
    y += 1e-3 * rng.standard_normal(y.shape)
    f, H, coh = mimo_h1(x, y, fs=fs, nperseg=1024, noverlap=512, window="hann")
    assert H.shape == (f.size, 2, 3) and coh.shape == (f.size, 2)
    sel = (f > 2.0) & (f < 150.0)
    for i in range(2):
        for j in range(3):
            _, h = signal.freqz(*filt[i][j], worN=f[sel], fs=fs)
            err = np.abs(20 * np.log10(np.abs(H[sel, i, j]) / np.abs(gain[i, j] * h)))
            assert np.max(err) < 0.5, (i, j)
    assert np.min(coh[sel]) > 0.99
    # one input at a time: the ordinary H1 and coherence of scipy
    f1, H1, c1 = mimo_h1(x[0], y, fs=fs, nperseg=1024, noverlap=512, window="hann")
    _, Pxy = signal.csd(x[0], y[0], fs=fs, nperseg=1024, noverlap=512, window="hann")
    _, Pxx = signal.welch(x[0], fs=fs, nperseg=1024, noverlap=512, window="hann")
    _, C = signal.coherence(x[0], y[0], fs=fs, nperseg=1024, noverlap=512, window="hann")
    np.testing.assert_allclose(H1[1:, 0, 0], (Pxy / Pxx)[1:], rtol=1e-10)
    np.testing.assert_allclose(c1[1:, 0], C[1:], rtol=1e-8)


@pytest.mark.parametrize("kind", ["ADC", "TVC"])
def test_displacement_blend_is_exact_for_consistent_signals_and_keeps_sensor_noise_out(model, kind):
    """f_blend: measured displacement below the crossover, twice-integrated acceleration above. Fed a
    consistent pair (x, x'') the commands are those of the raw-displacement controller; fed
    displacement noise alone, the commands carry far less of it above the crossover; the state round
    trip is exact. Both controllers share the estimator."""
    if kind == "ADC":
        d = design_adc(model, DT)

        def make(**extra):
            return ADC(DT, model, kp=d.kp, kfa=d.kfa, kfv=d.kfv, kfd=d.kfd, f_c=d.f_c, gravity_comp=False, **extra)
    else:
        gains = design_tvc(model, DT).gains

        def make(**extra):
            return TVC(DT, model, gains, **extra)
    t = np.arange(4000) * DT
    w = 2 * np.pi * np.array([0.7, 1.3, 2.1, 0.9, 1.7, 3.1, 2.6, 1.1])  # one per actuator
    x = 1e-3 * np.sin(np.outer(t, w))
    a = -x * w ** 2
    zero6, zero8 = np.zeros(6), np.zeros(8)

    def run(ctl, xs, accs):
        return np.array([ctl.step(zero6, zero6, zero6, xk, ak, zero8) for xk, ak in zip(xs, accs)])
    raw = run(make(), x, a)
    blended = run(make(f_blend=10.0), x, a)
    late = t > 1.0  # after the blend's start-up from rest
    assert np.max(np.abs(blended[late] - raw[late])) < 1e-3 * np.max(np.abs(raw[late]))
    noise = 2e-6 * np.random.default_rng(4).standard_normal((4000, 8))
    fs = 1.0 / DT
    bands = []
    for f_blend in (0.0, 10.0):
        u = run(make(f_blend=f_blend), noise, np.zeros((4000, 8)))
        f, P = signal.welch(u[:, 4], fs=fs, nperseg=512)
        bands.append(np.sum(P[(f > 35) & (f < 60)]))
    assert bands[1] < 0.2 * bands[0]
    with pytest.raises(ConfigurationError, match="f_blend"):
        make(f_blend=600.0)
    c1 = make(f_blend=10.0)
    run(c1, x[:500], a[:500])
    c2 = make(f_blend=10.0)
    c2.set_state(c1.get_state())
    np.testing.assert_array_equal(run(c1, x[500:900], a[500:900]), run(c2, x[500:900], a[500:900]))


def test_blend_crossover_is_where_the_two_sensors_are_equally_noisy():
    """At the crossover the displacement noise seen as acceleration, w^2 noise_x, is noise_a."""
    f = blend_crossover(NOISE_X, NOISE_A)
    assert (2 * math.pi * f) ** 2 * NOISE_X == pytest.approx(NOISE_A)
    assert f == pytest.approx(11.25, abs=0.01)
    with pytest.raises(ConfigurationError, match="noise_x"):
        blend_crossover(0.0, NOISE_A)


def test_pressure_lead_cancels_the_valve_and_the_command_hold(model):
    """The delta-p compensation's pressure lead times the valve and the zero-order hold of the command
    is 1 (no lag) over the band where the loaded actuators' pressure-dependent flow matters; the
    inverse valve alone, rolled off, lags by 10-15 degrees at 50 Hz."""
    c = ADC(DT, model, **design_adc(model, DT).parameters(), dp_comp=True)
    f = np.linspace(5.0, 50.0, 46)
    s = 2j * np.pi * f
    valve_hold = np.exp(-s * DT / 2) / (s * s / model.wv ** 2 + 2 * model.zv * s / model.wv + 1)
    lead = c.p_lead[0].freqresp(f, DT)[0] * c.p_lead[1].freqresp(f, DT)[0]
    e = lead * valve_hold
    assert np.max(np.abs(np.degrees(np.angle(e)))) < 0.5 and np.max(np.abs(e) - 1) < 0.03
    wc = 2 * np.pi * 500.0
    old = BiquadBank([[1 / model.wv ** 2, 2 * model.zv / model.wv, 1]], [[1 / wc ** 2, 2 / wc, 1]], DT)
    assert np.degrees(-np.angle(old.freqresp(f, DT)[0] * valve_hold))[-1] > 10.0


def test_adc_decouples_the_loaded_nonlinear_table_noise_free(model):
    """The direct loop with the nonlinear actuators (orifice flow, the verticals holding the weight):
    X -> Ry stays below -20 dB in (rad/s2)/g at 1 m/s2 RMS, as it does in the linear model, and the
    delta-p compensation is what keeps it there."""
    from shakefmu.signals.reference import make_reference
    from shakefmu.signals.test_signals import band_limited_random
    fs, dur = 1.0 / DT, 4.0
    acc = band_limited_random(dur, fs, 1.0, 100.0, 1.0, seed=1)
    ref = make_reference(acc, DT, fs=fs, f_hp=1.0, f_lp=200.0, pre=0.5, post=0.5, limits=None)
    p = design_adc(model, DT).parameters()
    worst = {}
    for dp in (True, False):
        o = simulate_sixdof(ADC(DT, model, **p, dp_comp=dp), [ref] + [None] * 5, dur + 1.0, noise_xa=0.0,
                            noise_aa=0.0)
        sel = (o["t"] > 1.0) & (o["t"] < 0.5 + dur)
        x, y = o["a_ref"][sel, 0], o["qdd"][sel, 4] * 9.80665
        fr, Pxy = signal.csd(x, y, fs=fs, nperseg=2000)
        _, Pxx = signal.welch(x, fs=fs, nperseg=2000)
        band = (fr >= 1.0) & (fr <= 50.0)
        worst[dp] = 20 * np.log10(np.max(np.abs(Pxy / Pxx)[band]))
    assert worst[True] < -20.0
    assert worst[False] > worst[True] + 10.0


def test_adc_refuses_a_kp_beyond_the_eq19_bound(model):
    bound = model.adc_bound()
    assert bound == pytest.approx(2 * 0.7 * 2 * math.pi * 120.0)
    with pytest.raises(ConfigurationError, match="eq. 19"):
        ADC(DT, model, kp=1.01 * bound, kfa=0.0, kfv=1.0)
    ADC(DT, model, kp=0.99 * bound, kfa=0.0, kfv=1.0)


def test_adc_design_margins_and_linear_decoupling(model):
    d = design_adc(model, DT)
    assert d.kp < d.bound
    assert d.gm_db == pytest.approx(10.0, abs=0.2) and d.pm_deg > 45.0
    f = np.linspace(1.0, 50.0, 99)
    H = closed_loop_frf(model, f, DT, adc=d)
    off = H * (1 - np.eye(6))
    assert 20 * np.log10(np.max(np.abs(off))) < -100.0        # decoupled in the linear model
    assert np.max(np.abs(20 * np.log10(np.abs(np.diagonal(H, axis1=1, axis2=2))))) < 1.0
    # TVC on the same model is not: the load's offset centre of gravity couples X with Ry
    t = design_tvc(model, DT)
    assert all(g >= 5.9 for g in t.gm_db) and all(p >= 44.9 for p in t.pm_deg)
    Ht = closed_loop_frf(model, f, DT, tvc=t)
    assert 20 * np.log10(np.max(np.abs(Ht[:, 4, 0]))) > -40.0


def test_matched_gc_makes_every_sampled_modal_loop_alike(model):
    """G_c,i(z) P_i,zoh(z) is one and the same loop for all six modes with pole-zero matching (the
    discrete plant's poles are exactly exp(p T)); Tustin leaves about 1 % between modes."""
    m = model
    wc = 2 * math.pi * 200.0
    z = np.exp(2j * np.pi * np.linspace(1, 60, 60) * DT)
    loops = {True: [], False: []}
    for lam in m.lam:
        den = np.polymul([1 / m.wv ** 2, 2 * m.zv / m.wv, 1], np.polymul([1 / m.kh, m.kce / m.A ** 2, lam], [1, 0]))
        bd, ad, _ = signal.cont2discrete(([m.kv * lam / m.A], den), DT, method="zoh")
        P = np.polyval(bd.ravel(), z) / np.polyval(ad, z)
        num = m.A / (m.kv * lam) * np.array([1 / m.kh, m.kce / m.A ** 2, lam])
        for matched in (True, False):
            bank = BiquadBank([num], [[1 / wc ** 2, 2 / wc, 1]], DT, matched=matched)
            g = np.polyval(bank.b[0], z) / np.polyval(bank.a[0], z)
            loops[matched].append(g * P)
    dev = {k: max(np.max(np.abs(lp / v[0] - 1)) for lp in v) for k, v in loops.items()}
    assert dev[True] < 1e-4  # what is left: the sampling zeros, slightly mode dependent
    assert dev[False] > 5e-3


def test_biquad_bank_matches_scipy_filtering():
    nums = [[1.0, 3.0, 2.0], [0.0, 5.0], [2.0]]
    dens = [[1e-4, 0.02, 1.0], [1.0, 30.0], [0.01, 1.0]]
    bank = BiquadBank(nums, dens, DT)
    x = np.random.default_rng(0).standard_normal((200, 3))
    y = np.array([bank.step(xi) for xi in x])
    for k in range(3):
        b, a = signal.bilinear(nums[k], dens[k], fs=1 / DT)
        np.testing.assert_allclose(y[:, k], signal.lfilter(b, a, x[:, k]), rtol=1e-10, atol=1e-12)
    bank.prime(np.ones(3))
    np.testing.assert_allclose(bank.step(np.ones(3)), [2.0, 5.0 / 30.0, 2.0], rtol=1e-8)


@pytest.mark.parametrize("kind", ["ADC", "TVC"])
def test_table_starts_at_rest_under_either_controller(model, kind):
    """Preloaded actuators and a primed gravity compensation: no sag transient when the loop closes."""
    if kind == "ADC":
        c = ADC(DT, model, **design_adc(model, DT).parameters(), dp_comp=True)
    else:
        c = TVC(DT, model, design_tvc(model, DT).gains, dp_comp=True)
    o = simulate_sixdof(c, [None] * 6, 0.3, noise_xa=0.0, noise_aa=0.0)
    assert np.max(np.abs(o["q"][:, :3])) < 1e-4  # [m]
    assert np.max(np.abs(o["q"][:, 3:])) < 1e-4  # [rad]


def test_adc_holds_gravity_through_measured_pressures(model):
    """Without the joint-space compensation (eqs. 9-10) ADC's proportional loop must sag to hold the
    load; with it the table stays within a few micrometres."""
    p = design_adc(model, DT).parameters()
    sag = {}
    for gc in (True, False):
        o = simulate_sixdof(ADC(DT, model, **p, gravity_comp=gc), [None] * 6, 0.4, noise_xa=0.0, noise_aa=0.0)
        sag[gc] = abs(o["q"][-1, 2])
    assert sag[True] < 0.2 * sag[False]



def test_the_design_preview_takes_back_the_closed_loops_tracking_delay():
    """tracking_delay is the delay the linear closed loop tracks with: the reference offered that
    much early leaves |1 - h_jj| at 6 Hz a few thousandths (under a tenth of the delayed loop's) and
    the phase within 0.1 deg over 0.5-10 Hz, for both designs and every DOF."""
    from shakefmu.catalogue import CONTROL_DECIMATION, STEP, sixdof_plant
    from shakefmu.control.sixdof import SixDofModel
    from shakefmu.design.sixdof import closed_loop_frf, design_adc, design_tvc, tracking_delay
    model, dt = SixDofModel(*sixdof_plant()), STEP * CONTROL_DECIMATION
    f = np.linspace(0.5, 10.0, 20)
    k6 = int(np.argmin(np.abs(f - 6.0)))
    for kw in (dict(adc=design_adc(model, dt)), dict(tvc=design_tvc(model, dt))):
        tau = tracking_delay(model, dt, **kw)
        assert 1e-3 < tau < 3e-3
        H = closed_loop_frf(model, f, dt, **kw)
        ahead = H * np.exp(2j * np.pi * f * tau)[:, None, None]
        for j in range(6):
            assert np.max(np.abs(np.degrees(np.angle(ahead[:, j, j])))) < 0.1
            assert abs(1 - ahead[k6, j, j]) < 0.1 * abs(1 - H[k6, j, j])
