"""HydraulicActuator FMU: servo valve + double-acting actuator (shakefmu.models.hydraulics)."""
from dataclasses import fields

from pythonfmu import DefaultExperiment

from shakefmu.fmi.runtime import ShakeSlave, Var, extrapolation_row, grouped_outputs
from shakefmu.models import hydraulics as H
from shakefmu.models.hydraulics import ActuatorParams, HydraulicActuator as Model

_D = ActuatorParams()
_PARAMS = [
    ("A", "m2", "piston area"),
    ("stroke", "m", "total stroke (end stop to end stop)"),
    ("dead_length", "m", "oil column left in a chamber at the end of stroke"),
    ("beta", "Pa", "effective bulk modulus of the oil"),
    ("Ps", "Pa", "supply pressure"),
    ("Pr", "Pa", "return pressure"),
    ("Cl", "m3/(s.Pa)", "internal leakage coefficient"),
    ("Q_rated", "m3/s", "rated valve flow at dp_rated and u_max"),
    ("dp_rated", "Pa", "total valve pressure drop at rated flow"),
    ("u_max", "V", "valve command saturation"),
    ("tau", "s", "first-order valve time constant (Nakata eq. 1)"),
    ("f_v", "Hz", "second-order valve natural frequency (ADC eq. 5)"),
    ("zeta_v", "1", "second-order valve damping ratio"),
    ("h_max", "s", "largest internal integration step"),
    ("pL0", "Pa", "load pressure at the start (preloaded by a static load)"),
]


class HydraulicActuator(ShakeSlave):
    """Servo-valve controlled hydraulic actuator (linear Nakata model or nonlinear orifice model)."""

    author = "shakefmu"
    description = "Servo valve + double-acting hydraulic actuator; force out, piston motion in"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-4)
    EXTRAPOLATED = ("xa", "va")  # the platform's side of the joint
    LATE = ("u",)  # the valve command of a sampled controller
    # the model keeps its inputs, outputs and state in one array, which the FMU's binary steps with
    # the compiled kernel (ShakeSlave.compiled_step)
    IO_INPUTS = {"u": H.U, "xa": H.XA, "va": H.VA}
    IO_SIZE = H.IO_SIZE
    C_STEP = H.actuator_step_c

    VARIABLES = (
        [Var(n, "parameter", u, d, getattr(_D, n)) for n, u, d in _PARAMS]
        + [Var("valve_order", "parameter", "", "servo valve model order (1 or 2)", _D.valve_order, "Integer"),
           Var("linear", "parameter", "", "linear flow and constant volumes (Nakata eqs. 1-2)", _D.linear, "Boolean"),
           extrapolation_row(),
           Var("u", "input", "V", "valve command", 0.0),
           Var("xa", "input", "m", "actuator (piston) displacement", 0.0),
           Var("va", "input", "m/s", "actuator (piston) velocity", 0.0),
           Var("Fa", "output", "N", "hydraulic force on the rod", attr="Fa_out"),
           Var("pL", "output", "Pa", "load pressure p1 - p2", attr="pL_out"),
           Var("p1", "output", "Pa", "chamber 1 pressure", attr="p1_out"),
           Var("p2", "output", "Pa", "chamber 2 pressure", attr="p2_out"),
           Var("xv", "output", "V", "valve spool position (volts equivalent)", attr="xv_out"),
           Var("kv", "calculatedParameter", "m3/(s.V)", "valve flow gain at zero load", attr="kv_out")]
    )

    def setup(self):
        vals = {f.name: getattr(self, f.name) for f in fields(ActuatorParams)}
        vals["valve_order"] = int(vals["valve_order"])
        vals["linear"] = bool(vals["linear"])
        self.model = Model(ActuatorParams(**vals), io=self.model_array())
        self._quiet()

    # outputs read the model state, so they are valid right after initialization
    def _outputs(self):
        m = self.model
        return m.force, m.load_pressure, m.p1, m.p2, m.xv

    @property
    def kv_out(self):
        return ActuatorParams(**{f.name: getattr(self, f.name) for f in fields(ActuatorParams)}).kv

    def step(self, t, h):
        self.compiled_flags(self.model.step_held(h), t, h)

    def compiled_io(self):
        slots = dict(self.IO_INPUTS, Fa=H.FA, pL=H.PL_OUT, p1=H.P1_OUT, p2=H.P2_OUT, xv=H.XV_OUT)
        return self._io, slots

    def compiled_flags(self, flags, t, h):
        m = self.model
        if flags == H.NEW_ZOH:  # (from the binary: nothing was done) the linear model's new step size
            flags = m.step_held(h)
        if flags & H.BEYOND_STROKE:
            self.warn_once("stroke", f"t={t:.4f} s: actuator displacement {self.xa:.4f} m is beyond the "
                                     f"stroke end (+-{0.5 * m.p.stroke:.4f} m)")
        if flags & H.CAVITATION:
            self.warn_once("cavitation", f"t={t:.4f} s: chamber pressure reached zero (cavitation); "
                                         "pressure clamped")
        if flags & (H.BEYOND_STROKE | H.CAVITATION):
            self._quiet()

    def _quiet(self):
        """The kernel's flags that were reported once: it returns them no more."""
        w = self._warned
        self._io[H.QUIET] = float((H.BEYOND_STROKE if "stroke" in w else 0) | (H.CAVITATION if "cavitation" in w else 0))

    def set_model_state(self, s):
        self.model.set_state(s)
        self._quiet()


grouped_outputs(HydraulicActuator, HydraulicActuator._outputs, ["Fa_out", "pL_out", "p1_out", "p2_out", "xv_out"])
