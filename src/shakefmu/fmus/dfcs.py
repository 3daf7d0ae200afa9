"""DFCS FMU: displacement-feedback PID with command shaping (shakefmu.control.dfcs)."""
from pythonfmu import DefaultExperiment

from shakefmu.control.dfcs import DFCS as Controller
from shakefmu.errors import ConfigurationError
from shakefmu.fmi.runtime import ShakeSlave, Var, array

N_COEF = 10


class DFCS(ShakeSlave):
    """Conventional displacement feedback with inverse closed-loop command shaping."""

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
        + array("num", N_COEF, "parameter", "", "shaping numerator coefficient, descending powers of s", [1.0] + [0.0] * (N_COEF - 1))
        + array("den", N_COEF, "parameter", "", "shaping denominator coefficient, descending powers of s", [1.0] + [0.0] * (N_COEF - 1))
        + [Var("x_ref", "input", "m", "reference displacement", 0.0),
           Var("xa_m", "input", "m", "measured actuator displacement", 0.0),
           Var("u", "output", "V", "valve command", attr="o_u"),
           Var("x_cmd", "output", "m", "shaped displacement command", attr="o_xc")]
    )

    def setup(self):
        nn, nd = int(self.n_num), int(self.n_den)
        if not (1 <= nn <= N_COEF and 1 <= nd <= N_COEF):
            raise ConfigurationError(f"DFCS: n_num and n_den must be 1..{N_COEF}, got {nn}, {nd}")
        self.ctrl = None
        self.dt = None

    o_u = property(lambda self: self.ctrl.u if self._ready and self.ctrl else 0.0)
    o_xc = property(lambda self: self.ctrl.x_cmd if self._ready and self.ctrl else 0.0)

    def _make(self, h):
        nn, nd = int(self.n_num), int(self.n_den)
        self.ctrl = Controller(h, self.kp, self.ki, self.kd, self.fd, self.num[:nn], self.den[:nd], self.u_max)
        self.dt = h

    def step(self, t, h):
        # a sampled controller: designed for one rate, discretized on the first step
        if self.ctrl is None:
            self._make(h)
        elif abs(h - self.dt) > 1e-12 * self.dt:
            raise ConfigurationError(f"DFCS runs at a fixed rate: step changed from {self.dt} s to {h} s")
        self.ctrl.step(self.x_ref, self.xa_m)

    def get_model_state(self):
        return {"dt": self.dt, "ctrl": self.ctrl.get_state() if self.ctrl else None}

    def set_model_state(self, s):
        if s["dt"] is None:
            self.ctrl, self.dt = None, None
        else:
            self._make(s["dt"])
            self.ctrl.set_state(s["ctrl"])

    def is_finite(self):
        return True  # no continuous state: outputs are table look-ups / a sampled controller
