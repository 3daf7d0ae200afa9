"""ADC FMU: acceleration decoupling control of the 6-DOF table (shakefmu.control.sixdof.ADC)."""
from pythonfmu import DefaultExperiment

from shakefmu.control.sixdof import ADC as Controller
from shakefmu.fmi.runtime import Var
from shakefmu.fmus.sixdof_common import SixDofControllerSlave, element_properties


class ADC(SixDofControllerSlave):
    """Modal control with inverse actuator dynamics and joint-space gravity compensation: 4 tuning parameters."""

    NAME = "ADC"

    author = "shakefmu"
    description = ("ADC (6-DOF): modal proportional control, inverse actuator dynamics, gravity/Coriolis "
                   "compensation, command feed-forward")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-4)

    VARIABLES = (
        [Var("kp", "parameter", "1/s", "modal proportional gain (eq. 19: kp < 2 zeta_v omega_v)", 150.0),
         Var("kfa", "parameter", "s", "acceleration command feed-forward", 1.8e-3),
         Var("kfv", "parameter", "1", "velocity command feed-forward", 0.64),
         Var("kfd", "parameter", "1", "displacement command gain", 1.0),
         Var("f_c", "parameter", "Hz", "roll-off that makes G_c and G_d proper", 200.0),
         Var("gravity_comp", "parameter", "", "gravity and Coriolis compensation (eqs. 9-10)", True, "Boolean")]
        + SixDofControllerSlave.ROWS
    )

    def make_controller(self, h):
        return Controller(h, self.plant, self.kp, self.kfa, self.kfv, self.kfd, self.f0, self.zeta0, self.f_c,
                          bool(self.gravity_comp), self.u_max, bool(self.dp_comp), self.f_blend, io=self.model_array())


element_properties(ADC, "o_u", 8, lambda s: s._u())
