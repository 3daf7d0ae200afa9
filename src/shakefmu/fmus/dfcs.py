"""DFCS FMU: displacement-feedback PID with command shaping (shakefmu.control.dfcs)."""
from pythonfmu import DefaultExperiment

from shakefmu.control.dfcs import DFCS as Controller
from shakefmu.errors import ConfigurationError
from shakefmu.fmi.runtime import Var, array
from shakefmu.fmus.common import DELTA_P_VARIABLES, SAMPLE_PERIOD_VARIABLES, SampledControllerSlave

N_COEF = 16  # a two-storey specimen table: 13 shaping coefficients, with the delay


class DFCS(SampledControllerSlave):
    """Conventional displacement feedback with inverse closed-loop command shaping."""

    NAME = "DFCS"

    author = "shakefmu"
    description = "Displacement PID + command shaping; reference and measured displacement in, valve command out"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-4)

    VARIABLES = (
        [Var("kp", "parameter", "V/m", "proportional gain", 100.0),
         Var("ki", "parameter", "V/(m.s)", "integral gain", 0.0),
         Var("kd", "parameter", "V.s/m", "derivative gain", 0.0),
         Var("fd", "parameter", "Hz", "derivative low-pass corner", 200.0),
         Var("u_max", "parameter", "V", "command limit", 10.0),
         Var("n_num", "parameter", "", "number of shaping numerator coefficients used", 1, "Integer"),
         Var("n_den", "parameter", "", "number of shaping denominator coefficients used", 1, "Integer")]
        + DELTA_P_VARIABLES
        + SAMPLE_PERIOD_VARIABLES
        + array("num", N_COEF, "parameter", "", "shaping numerator coefficient, descending powers of s", [1.0] + [0.0] * (N_COEF - 1))
        + array("den", N_COEF, "parameter", "", "shaping denominator coefficient, descending powers of s", [1.0] + [0.0] * (N_COEF - 1))
        + [Var("x_ref", "input", "m", "reference displacement", 0.0),
           Var("xa_m", "input", "m", "measured actuator displacement", 0.0),
           Var("u_ext", "input", "V", "drive added to the command (identification excitation)", 0.0),
           Var("u", "output", "V", "valve command", attr="o_u"),
           Var("u_lin", "output", "V", "valve command before the load-pressure compensation", attr="o_ul"),
           Var("x_cmd", "output", "m", "shaped displacement command", attr="o_xc")]
    )

    def setup(self):
        nn, nd = int(self.n_num), int(self.n_den)
        if not (1 <= nn <= N_COEF and 1 <= nd <= N_COEF):
            raise ConfigurationError(f"DFCS: n_num and n_den must be 1..{N_COEF}, got {nn}, {nd}")
        super().setup()

    def make_controller(self, h):
        nn, nd = int(self.n_num), int(self.n_den)
        return Controller(h, self.kp, self.ki, self.kd, self.fd, self.num[:nn], self.den[:nd], self.u_max,
                          self.delta_p(h))

    def sample(self):
        self.ctrl.step(self.x_ref, self.xa_m, self.u_ext, self.pL)


DFCS.controller_outputs([("o_u", "u"), ("o_ul", "u_lin"), ("o_xc", "x_cmd")])
