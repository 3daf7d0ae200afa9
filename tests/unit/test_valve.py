"""Load-pressure compensation against the nonlinear valve flow of the actuator model."""
import math

import pytest

from shakefmu.control.valve import DeltaPCompensation
from shakefmu.errors import ConfigurationError
from shakefmu.models.hydraulics import ActuatorParams, HydraulicActuator


@pytest.mark.parametrize("u", [2.0, -3.0])
@pytest.mark.parametrize("pL", [0.0, 4e6, -6e6])
def test_compensated_command_restores_the_linear_flow_gain(u, pL):
    p = ActuatorParams()
    a = HydraulicActuator(p)
    pm = 0.5 * (p.Ps + p.Pr)
    p1, p2 = pm + pL / 2, pm - pL / 2
    uc = DeltaPCompensation(p.Ps, p.Pr)(u, pL)
    # the spool at its steady position for command uc; flow into chamber 1 from the model's equations
    _, _, dp1, _ = a.derivative(uc, 0.0, p1, p2, uc, 0.0, 0.0)
    V1 = a._V0
    q1 = dp1 * V1 / p.beta + p.Cl * (p1 - p2)
    assert q1 == pytest.approx(p.kv * u, rel=1e-9)      # what the linear model (Nakata eq. 1) assumes


def test_zero_pressure_is_identity_and_bad_pressures_refused():
    c = DeltaPCompensation(20.7e6, 0.35e6)
    assert c(1.5, 0.0) == 1.5 and c(-1.5, 0.0) == -1.5
    assert math.isfinite(c(5.0, 1e9))                   # bounded near stall
    with pytest.raises(ConfigurationError, match="Ps - Pr"):
        DeltaPCompensation(1e6, 2e6)


def _flow_gain(comp, f=10.0, r0=0.1, dt=5e-4, tau=0.01, sub=20):
    """Fundamental of the valve flow over that of the linear model's (Nakata eq. 1), for a sine command
    at ``f`` [Hz] compensated at the control rate and held, a first-order valve (time constant ``tau``)
    and an orifice flow q = kv xv sqrt(1 - sgn(xv) pL / (Ps - Pr)) at a load pressure in phase with
    acceleration (ratio ``r0`` of Ps - Pr)."""
    import numpy as np
    w, n = 2 * math.pi * f, int(round(2.0 / dt))
    dp = comp.dp
    xv = xl = 0.0
    a = math.exp(-dt / sub / tau)
    q, ql = [], []
    for k in range(n):
        t = k * dt
        uc = comp(math.sin(w * t), r0 * dp * math.cos(w * t))
        u = math.sin(w * t)
        for j in range(sub):
            ts = t + (j + 1) * dt / sub
            xv = uc + (xv - uc) * a
            xl = u + (xl - u) * a
            r = r0 * math.cos(w * ts)
            q.append(xv * math.sqrt(1.0 - (r if xv >= 0 else -r)))
            ql.append(xl)
    ts = (np.arange(len(q)) + 1) * dt / sub
    keep = ts >= 1.0  # whole periods after the valve's start-up
    e = np.exp(-1j * w * ts[keep])
    return abs(np.sum(np.array(q)[keep] * e)) / abs(np.sum(np.array(ql)[keep] * e))


def test_the_pressure_lead_takes_the_valve_lag_out_of_the_compensation():
    """The orifice flow behind a lagging valve raises the flow gain (first order in the pressure ratio).
    Compensating with the pressure as measured corrects the flow a valve lag late and leaves that gain
    as it was; led by the valve's dynamics (a first-order valve, 10 ms, at 2 kHz), the compensation
    brings it to the linear model's."""
    p = ActuatorParams()
    none = _flow_gain(DeltaPCompensation(p.Ps, p.Pr, r_max=1e-12))  # (a ratio clipped to nothing: no correction)
    plain = _flow_gain(DeltaPCompensation(p.Ps, p.Pr))
    led = _flow_gain(DeltaPCompensation(p.Ps, p.Pr, dt=5e-4, valve={"valve_order": 1, "tau": 0.01}))
    assert none - 1.0 > 0.015                                # measured: +2.3 % at 10 Hz, pressure ratio 0.1
    assert plain == pytest.approx(none, abs=0.002)           # measured: +2.3 %
    assert abs(led - 1.0) < 0.25 * (none - 1.0)              # measured: -0.4 %


def test_pressure_lead_is_unity_at_dc_and_refuses_a_bad_valve():
    from shakefmu.control.valve import pressure_lead
    for order, kw in ((1, {"tau": 0.01}), (2, {"w_v": 2 * math.pi * 100, "zeta_v": 0.7})):
        for num, den in pressure_lead(5e-4, order, **kw):
            assert num[-1] == den[-1] == 1.0
    with pytest.raises(ConfigurationError, match="order must be 1 or 2"):
        pressure_lead(5e-4, 3, tau=0.01)
    with pytest.raises(ConfigurationError, match="time constant"):
        pressure_lead(5e-4, 1, tau=0.0)
    with pytest.raises(ConfigurationError, match="control period"):
        DeltaPCompensation(20.7e6, 0.35e6, valve={"valve_order": 1, "tau": 0.01})


@pytest.mark.parametrize("kw,words", [({"lead_order": 3}, "'dp_lead' must be 0"),
                                      ({"lead_order": 1, "valve_tau": 0.0}, "'valve_tau' must be > 0"),
                                      ({"lead_order": 2, "valve_f": -1.0}, "'valve_f' must be > 0")])
def test_a_bad_lead_is_refused_by_the_parameter_name(kw, words):
    from shakefmu.control.valve import delta_p_compensation
    assert delta_p_compensation(False, 20.7e6, 0.35e6, 5e-4, **kw) is None  # off: nothing is built
    with pytest.raises(ConfigurationError, match=words):
        delta_p_compensation(True, 20.7e6, 0.35e6, 5e-4, **kw)


def test_the_shipped_attc_leads_by_its_own_actuators_valve_and_dfcs_does_not():
    """A lab's plant (here a 20 ms valve) reaches ATTC's lead; DFCS compensates the pressure as measured."""
    from shakefmu import catalogue
    attc = catalogue.uniaxial_attc(plant={"HydraulicActuator": {"tau": 0.02}}).parameter_values("ctrl")
    assert (attc["dp_comp"], attc["dp_lead"], attc["valve_tau"]) == (True, 1, 0.02)
    dfcs = catalogue.uniaxial_dfcs().parameter_values("ctrl")
    assert (dfcs["dp_comp"], dfcs["dp_lead"]) == (True, 0)
