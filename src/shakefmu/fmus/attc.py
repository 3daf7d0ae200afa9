"""ATTC FMU: acceleration trajectory tracking control (shakefmu.control.attc)."""
from pythonfmu import DefaultExperiment

from shakefmu.control import attc as K
from shakefmu.control.attc import ATTC as Controller
from shakefmu.errors import ConfigurationError
from shakefmu.fmi.runtime import Var, array
from shakefmu.fmus.common import DELTA_P_VARIABLES, SAMPLE_PERIOD_VARIABLES, SampledControllerSlave
from shakefmu.models.hydraulics import ActuatorParams
from shakefmu.models.uniaxial import UniaxialParams, nakata_polynomials

N_COEF = 12
# stand-alone defaults: the analytic bare-table model (Nakata eqs. 12-13) of the default plant;
# systems set the identified model (shakefmu design)
_NK = nakata_polynomials(ActuatorParams(), UniaxialParams())
_XA_NUM, _XA_DEN = _NK["xa_u"]
_AT_NUM, _AT_DEN = _NK["at_u"]


def _pad(c):
    return list(c) + [0.0] * (N_COEF - len(c))


class ATTC(SampledControllerSlave):
    """Acceleration feed-forward + shaped, delayed, Kalman-filtered PD displacement feedback."""

    NAME = "ATTC"
    # the controller lives in the adapter's array, which the FMU's binary steps with the compiled
    # kernel (ShakeSlave.compiled_step): the inputs at the controller's input slots
    IO_INPUTS = {"v_ref": K.V_REF, "d_ref": K.D_REF, "xa_m": K.XA_M, "pL": K.PL_IN}
    IO_SIZE = K.IO_SIZE
    IO_NUMPY = True  # the controller's filters are views of it
    C_STEP = K.attc_step_c
    SAMPLED_OUTPUTS = slice(K.U, K.X_EST + 1)

    author = "shakefmu"
    description = ("ATTC (Nakata 2010): reference velocity/displacement and measured displacement in, "
                   "valve command out")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-4)

    VARIABLES = (
        [Var("n_at_num", "parameter", "", "coefficients used in at_num", len(_AT_NUM), "Integer"),
         Var("n_at_den", "parameter", "", "coefficients used in at_den", len(_AT_DEN), "Integer"),
         Var("n_xa_num", "parameter", "", "coefficients used in xa_num", len(_XA_NUM), "Integer"),
         Var("n_xa_den", "parameter", "", "coefficients used in xa_den", len(_XA_DEN), "Integer")]
        + array("at_num", N_COEF, "parameter", "", "H_at_u numerator [m/s2/V], descending powers of s", _pad(_AT_NUM))
        + array("at_den", N_COEF, "parameter", "", "H_at_u denominator, descending powers of s", _pad(_AT_DEN))
        + array("xa_num", N_COEF, "parameter", "", "H_xa_u numerator [m/V], descending powers of s", _pad(_XA_NUM))
        + array("xa_den", N_COEF, "parameter", "", "H_xa_u denominator, descending powers of s", _pad(_XA_DEN))
        + [Var("lf_order", "parameter", "", "order of the Bessel low-pass G_lf", 3, "Integer"),
           Var("f_lf", "parameter", "Hz", "G_lf delay frequency (DC group delay 1/(2 pi f_lf))", 100.0),
           Var("tau", "parameter", "s", "intentional delay constant of G_t = (1 - tau s)/(1 + tau s)", 1.25e-4),
           Var("kp", "parameter", "V/m", "displacement feedback proportional gain", 75.0),
           Var("kd", "parameter", "V.s/m", "displacement feedback derivative gain", 0.0),
           Var("fd", "parameter", "Hz", "derivative low-pass corner", 50.0),
           Var("q_kf", "parameter", "V2", "Kalman input-noise variance", 1e-6),
           Var("r_kf", "parameter", "m2", "Kalman displacement-noise variance", 4e-12),
           Var("u_max", "parameter", "V", "command limit", 10.0)]
        + DELTA_P_VARIABLES
        + SAMPLE_PERIOD_VARIABLES
        + [Var("v_ref", "input", "m/s", "reference table velocity (preview)", 0.0),
           Var("d_ref", "input", "m", "reference table displacement (preview)", 0.0),
           Var("xa_m", "input", "m", "measured actuator displacement", 0.0),
           Var("u", "output", "V", "valve command u = u_ff + u_fb (eq. 20)", attr="o_u"),
           Var("u_ff", "output", "V", "acceleration feed-forward command (eq. 15)", attr="o_uff"),
           Var("u_fb", "output", "V", "displacement feedback command (eq. 19)", attr="o_ufb"),
           Var("x_ref", "output", "m", "shaped reference actuator displacement (eq. 16)", attr="o_xr"),
           Var("x_est", "output", "m", "Kalman estimate of the actuator displacement (eq. 18)", attr="o_xe")]
    )

    def setup(self):
        counts = {n: int(getattr(self, "n_" + n)) for n in ("at_num", "at_den", "xa_num", "xa_den")}
        for n, k in counts.items():
            if not 1 <= k <= N_COEF:
                raise ConfigurationError(f"ATTC: n_{n} must be 1..{N_COEF}, got {k}")
        self.coef = {n: list(getattr(self, n)[:k]) for n, k in counts.items()}
        super().setup()

    def make_controller(self, h):
        c = self.coef
        return Controller(h, c["at_num"], c["at_den"], c["xa_num"], c["xa_den"], self.lf_order, self.f_lf,
                          self.tau, self.kp, self.kd, self.fd, self.q_kf, self.r_kf, self.u_max, self.delta_p(h),
                          io=self.model_array())

    def sample(self):
        self.ctrl.step(self.v_ref, self.d_ref, self.xa_m, self.pL)

    def compiled_io(self):
        return self._io, dict(self.IO_INPUTS, u=K.U, u_ff=K.U_FF, u_fb=K.U_FB, x_ref=K.X_REF, x_est=K.X_EST)

    def compiled_flags(self, flags, t, h):
        if flags == K.NEED_PYTHON:  # (nothing was done) the first sample, or a step of another rate
            SampledControllerSlave.step(self, t, h)


ATTC.controller_outputs([("o_u", "u"), ("o_uff", "u_ff"), ("o_ufb", "u_fb"), ("o_xr", "x_ref"), ("o_xe", "x_est")])
