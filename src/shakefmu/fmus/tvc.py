"""TVC FMU: three-variable control per task-space DOF of the 6-DOF table (shakefmu.control.sixdof.TVC)."""
from pythonfmu import DefaultExperiment

from shakefmu.control.sixdof import TVC as Controller, TVCGains
from shakefmu.fmi.runtime import Var
from shakefmu.fmus.sixdof_common import DOFS, SixDofControllerSlave, element_properties

# stand-alone defaults of the same order as the shipped design (shakefmu.design.sixdof.design_tvc)
_START = {"kbf": 1600.0, "kbv": 5e-3, "kba": 6e-5, "kfd": 1.0, "kfv": 0.03, "kfa": 4e-5}
_UNITS = {"kbv": "s", "kba": "s2", "kfd": "1", "kfv": "s", "kfa": "s2"}
_DESC = {"kbf": "loop gain", "kbv": "velocity feedback", "kba": "acceleration feedback",
         "kfd": "displacement command gain", "kfv": "velocity command feed-forward",
         "kfa": "acceleration command feed-forward"}


def _gain_rows():
    rows = []
    for n in TVCGains.NAMES:
        for k, d in enumerate(DOFS):
            unit = ("V/m" if k < 3 else "V/rad") if n == "kbf" else _UNITS[n]
            rows.append(Var(f"{n}[{k + 1}]", "parameter", unit, f"{_DESC[n]} ({d})", _START[n], attr=f"{n}[{k}]"))
    return rows


class TVC(SixDofControllerSlave):
    """Per-DOF displacement, velocity and acceleration feedback with command feed-forward: 36 parameters."""

    NAME = "TVC"

    author = "shakefmu"
    description = "TVC (6-DOF): three-variable control per task-space DOF, mapped to the valves through J"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-4)

    VARIABLES = (
        _gain_rows()
        + [Var("f_cf", "parameter", "Hz", "crossover of the actuator velocity estimate", 5.0)]
        + SixDofControllerSlave.ROWS
    )

    def make_controller(self, h):
        gains = TVCGains(*(list(getattr(self, n)) for n in TVCGains.NAMES))
        return Controller(h, self.plant, gains, self.f0, self.zeta0, self.f_cf, self.u_max, bool(self.dp_comp),
                          self.f_blend, io=self.model_array())


element_properties(TVC, "o_u", 8, lambda s: s._u())
