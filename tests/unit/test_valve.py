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
