"""The actuator-platform FMU pair against Nakata eqs. (12)-(13) and the coupling analysis (docs/design.md section 4)."""

import control
import numpy as np
import pytest

from helpers import oil_mode, plant_pair, prony_modes
from shakefmu.cosim.master import Master
from shakefmu.cosim.observers import MemoryRecorder
from shakefmu.design.analytic import linear_ss, nakata_tfs, oil_column_mode
from shakefmu.design.coupling import coupled_oil_column
from shakefmu.models.hydraulics import ActuatorParams
from shakefmu.models.uniaxial import UniaxialParams
from shakefmu.signals.test_signals import multisine
from shakefmu.catalogue import STEP


def test_pair_reproduces_nakata_eq12_eq13(fmu_dir):
    """Linear mode at the shipped step: |H| within 0.5 dB and phase within 3 deg, 0.5-50 Hz."""
    h = STEP
    period = 4.0
    r, freqs = multisine(period, 1 / h, np.arange(0.5, 50.01, 0.25), amplitude=0.05, seed=3)
    kp = 20.0  # weak displacement loop (0.26 Hz) only holds the table centre
    sysm = plant_pair(fmu_dir, h, ct=0.0, stop=3 * period)

    def drive(n, t, m):
        m.set_input("actuator", "u", r[n % r.size] - kp * m.value("platform", "xa"))

    rec = MemoryRecorder(["actuator.u", "platform.xa", "platform.at"])
    Master(sysm, observers=[rec], manipulators=[drive]).run()
    # row n+1 holds the command applied over [t_n, t_n+1] and the response at t_n+1
    N = r.size
    u, xa, at = (rec[c][-N:] for c in ("actuator.u", "platform.xa", "platform.at"))
    k = np.round(freqs * period).astype(int)
    U, X, A = (np.fft.rfft(x)[k] for x in (u, xa, at))
    tfs = nakata_tfs(ActuatorParams(linear=True), UniaxialParams(ct=0.0))
    z = np.exp(1j * 2 * np.pi * freqs * h)
    for meas, key in ((X / U, "xa_u"), (A / U, "at_u")):
        # reference: the same continuous TF under zero-order hold (python-control), one step ahead
        ref = np.array([control.evalfr(control.sample_system(tfs[key], h, "zoh"), zz) for zz in z]) * z
        db = 20 * np.log10(np.abs(meas / ref))
        deg = np.degrees(np.angle(meas / ref))
        assert np.max(np.abs(db)) < 0.5, f"{key}: magnitude off by {np.max(np.abs(db)):.3f} dB"
        assert np.max(np.abs(deg)) < 3.0, f"{key}: phase off by {np.max(np.abs(deg)):.3f} deg"
        # and against the continuous equations themselves, where the ZOH half-step is small
        cont = tfs[key](1j * 2 * np.pi * freqs)
        lo = freqs <= 20
        assert np.max(np.abs(20 * np.log10(np.abs(meas[lo] / cont[lo])))) < 0.5


def _free_response(fmu_dir, h, algorithm, duration, extrapolate=False):
    sysm = plant_pair(fmu_dir, h, algorithm=algorithm, stop=duration, extrapolate=extrapolate)
    pulse = int(round(0.002 / h))

    def kick(n, t, m):
        m.set_input("actuator", "u", 1.0 if n < pulse else 0.0)

    rec = MemoryRecorder(["actuator.Fa"])
    Master(sysm, observers=[rec], manipulators=[kick]).run()
    return rec["actuator.Fa"], pulse


@pytest.mark.parametrize("h", [5e-4, 2.5e-4])
def test_gauss_seidel_keeps_oil_column_damping(fmu_dir, h):
    a, p = ActuatorParams(linear=True), UniaxialParams()
    f_mono, z_mono = oil_column_mode(linear_ss(a, p))
    fa, pulse = _free_response(fmu_dir, h, "gauss-seidel", 0.6)
    f_cs, z_cs = oil_mode(prony_modes(fa[pulse + 20:], h, 6))
    assert z_cs == pytest.approx(z_mono, rel=0.05)          # acceptance: within 5 % of monolithic
    assert f_cs == pytest.approx(f_mono, rel=0.01)
    f_an, z_an = coupled_oil_column(a, p, h, "gauss-seidel")
    assert z_cs == pytest.approx(z_an, rel=0.01)            # co-simulation = exact coupled analysis


def test_jacobi_diverges_at_half_millisecond(fmu_dir):
    h = 5e-4
    a, p = ActuatorParams(linear=True), UniaxialParams()
    f_an, z_an = coupled_oil_column(a, p, h, "jacobi")
    assert z_an < 0                                          # negative damping
    fa, pulse = _free_response(fmu_dir, h, "jacobi", 2.0)
    f_cs, z_cs = oil_mode(prony_modes(fa[pulse + 20: pulse + 400], h, 6))
    assert z_cs == pytest.approx(z_an, rel=0.05)
    early = np.max(np.abs(fa[pulse + 20: pulse + 220]))
    late = np.max(np.abs(fa[-200:]))
    assert late > 100 * early                                # the oscillation grows without bound


def test_jacobi_needs_a_smaller_step(fmu_dir):
    """What docs/design.md section 4 says third-party Jacobi masters need: at 0.1 ms it is stable again."""
    h = 1e-4
    fa, pulse = _free_response(fmu_dir, h, "jacobi", 0.3)
    f_cs, z_cs = oil_mode(prony_modes(fa[pulse + 50: pulse + 2000], h, 6))
    f_an, z_an = coupled_oil_column(ActuatorParams(linear=True), UniaxialParams(), h, "jacobi")
    assert z_cs > 0 and z_cs == pytest.approx(z_an, rel=0.05)


@pytest.mark.parametrize("h", [5e-4, 2.5e-4])
def test_jacobi_with_extrapolated_inputs_keeps_oil_column_damping(fmu_dir, h):
    """What the SSP archives do for Jacobi masters: both FMUs hold their plant-joint input at its
    extrapolation to the middle of the step. The co-simulated pair has the damping the exact
    analysis of that scheme gives, and that is the monolithic damping within 1 %, where plain
    Jacobi keeps a quarter of it (0.25 ms) or goes unstable (0.5 ms)."""
    a, p = ActuatorParams(linear=True), UniaxialParams()
    f_mono, z_mono = oil_column_mode(linear_ss(a, p))
    f_an, z_an = coupled_oil_column(a, p, h, "jacobi-extrapolated")
    assert z_an == pytest.approx(z_mono, rel=0.01) and f_an == pytest.approx(f_mono, rel=0.01)
    assert coupled_oil_column(a, p, h, "jacobi")[1] < 0.3 * z_mono
    fa, pulse = _free_response(fmu_dir, h, "jacobi", 0.6, extrapolate=True)
    f_cs, z_cs = oil_mode(prony_modes(fa[pulse + 20:], h, 6))
    assert z_cs == pytest.approx(z_an, rel=0.02)
    assert f_cs == pytest.approx(f_an, rel=0.005)
    # and off, the same FMUs give plain Jacobi's damping: the parameter is what changes it
    fa0, _ = _free_response(fmu_dir, h, "jacobi", 0.6)
    assert oil_mode(prony_modes(fa0[pulse + 20: pulse + 400], h, 6))[1] < 0.5 * z_cs


def test_shipped_spec_declares_the_order_that_works():
    from shakefmu.cosim.ssp import read_ssd
    from conftest import ROOT
    for name in ("uniaxial_dfcs", "uniaxial_dfcs_payload", "uniaxial_attc", "uniaxial_attc_payload"):
        s = read_ssd(ROOT / "system_specs" / f"{name}.ssd")
        assert s.algorithm == "gauss-seidel"
        assert s.order.index("platform") < s.order.index("actuator")
        assert s.step == STEP
