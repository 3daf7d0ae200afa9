"""Variable rows shared by the 6-DOF adapters: the platform's and the actuators' parameter sets
(the controllers carry the same names, so one parameter set serves plant and model) and task-space
signal arrays with per-DOF units.

Bundled into the 6-DOF FMUs, so it imports relatively (the bundle is not named shakefmu)."""
import numpy as np

from ..control import sixdof as K
from ..fmi.runtime import Var, array, grouped_outputs
from .common import SAMPLE_PERIOD_VARIABLES, SampledControllerSlave
from ..models.sixdof import DOFS, SixDofParams, actuator_params  # noqa: F401 (DOFS: the adapters' import)

_P = SixDofParams()
_A = actuator_params()

#: (name, unit, description) of the scalar platform parameters
PLATFORM_SCALARS = [
    ("m_table", "kg", "table mass"),
    ("m_load", "kg", "load (payload) mass"),
    ("stroke", "m", "total actuator stroke; end stops at +-stroke/2 from the work-ready length"),
]
#: (name, n, unit, description) of the platform's array parameters
PLATFORM_ARRAYS = [
    ("I_table", 3, "kg.m2", "table principal moment of inertia about its centre of gravity"),
    ("c_table", 3, "m", "table centre of gravity from the control point, platform frame"),
    ("I_load", 3, "kg.m2", "load principal moment of inertia about its centre of gravity"),
    ("c_load", 3, "m", "load centre of gravity from the control point, platform frame"),
    ("ux", 8, "m", "upper gimbal x, platform frame"), ("uy", 8, "m", "upper gimbal y, platform frame"),
    ("uz", 8, "m", "upper gimbal z, platform frame"), ("bx", 8, "m", "lower gimbal x, world frame"),
    ("by", 8, "m", "lower gimbal y, world frame"), ("bz", 8, "m", "lower gimbal z, world frame"),
]
#: the actuator parameters a model-based controller needs (HydraulicActuator's names)
ACTUATOR_MODEL = [
    ("A", "m2", "piston area"), ("dead_length", "m", "oil column left at the end of stroke"),
    ("beta", "Pa", "effective bulk modulus"), ("Ps", "Pa", "supply pressure"), ("Pr", "Pa", "return pressure"),
    ("Cl", "m3/(s.Pa)", "leakage (flow-pressure) coefficient k_ce"),
    ("Q_rated", "m3/s", "rated valve flow at dp_rated and u_max"), ("dp_rated", "Pa", "valve drop at rated flow"),
    ("u_max", "V", "valve command limit"), ("f_v", "Hz", "valve natural frequency"),
    ("zeta_v", "1", "valve damping ratio"),
]


def platform_rows(extra_scalars=()):
    rows = [Var(n, "parameter", u, d, getattr(_P, n)) for n, u, d in list(PLATFORM_SCALARS) + list(extra_scalars)]
    for n, k, u, d in PLATFORM_ARRAYS:
        rows += array(n, k, "parameter", u, d, list(getattr(_P, n)))
    return rows


def actuator_rows():
    return [Var(n, "parameter", u, d, getattr(_A, n)) for n, u, d in ACTUATOR_MODEL]


def platform_params(slave):
    """SixDofParams from a slave's parameter attributes."""
    vals = {n: getattr(slave, n) for n, *_ in PLATFORM_SCALARS}
    vals.update({n: list(getattr(slave, n)) for n, *_ in PLATFORM_ARRAYS})
    for f in ("k_stop", "c_stop", "g", "h_max"):
        if hasattr(slave, f):
            vals[f] = getattr(slave, f)
    return SixDofParams(**vals)


def actuator_model_params(slave):
    """The controller's actuator model (ActuatorParams) from its parameter attributes."""
    vals = {n: getattr(slave, n) for n, *_ in ACTUATOR_MODEL}
    return actuator_params(**vals, stroke=slave.stroke)


def task_rows(prefix, causality, units, description, attr, depends=()):
    """Rows ``<prefix>_x .. <prefix>_rz`` (translations, then rotations): inputs backed by the list
    ``attr``, outputs by the properties ``<attr>0..5`` (see :func:`element_properties`)."""
    if causality == "input":
        return [Var(f"{prefix}_{d}", causality, units[0] if k < 3 else units[1], f"{description} ({d})", 0.0,
                    attr=f"{attr}[{k}]") for k, d in enumerate(DOFS)]
    return [Var(f"{prefix}_{d}", causality, units[0] if k < 3 else units[1], f"{description} ({d})",
                depends=depends, attr=f"{attr}{k}") for k, d in enumerate(DOFS)]


def output_rows(name, n, unit, description, attr, depends=()):
    """Output rows ``name[1]..name[n]`` read through the properties ``<attr>0..n-1``."""
    return [Var(f"{name}[{k + 1}]", "output", unit, f"{description} ({k + 1})", depends=depends,
                attr=f"{attr}{k}") for k in range(n)]


def element_properties(cls, attr, n, source):
    """Give ``cls`` the properties ``<attr>0..n-1`` returning ``source(self)[k]`` (0 before setup)."""
    grouped_outputs(cls, source, [f"{attr}{k}" for k in range(n)])


class SixDofControllerSlave(SampledControllerSlave):
    """Base of the 6-DOF controller adapters: the reference triple and the measurements in, eight
    valve commands out, the plant model from the platform's and actuators' parameter names."""

    ROWS = (platform_rows() + actuator_rows()
            + [Var("f0", "parameter", "Hz", "TVC input filter frequency (0: use the reference triple as given)", 0.0),
               Var("zeta0", "parameter", "1", "TVC input filter damping", 0.7),
               Var("dp_comp", "parameter", "", "compensate the valve flow for the load pressure", True, "Boolean"),
               Var("f_blend", "parameter", "Hz", "crossover of the complementary displacement estimate (measured "
                   "displacement below, integrated acceleration above; 0: the raw displacement)", 0.0)]
            + SAMPLE_PERIOD_VARIABLES
            + task_rows("a_ref", "input", ("m/s2", "rad/s2"), "reference acceleration", "a_ref")
            + task_rows("v_ref", "input", ("m/s", "rad/s"), "reference velocity", "v_ref")
            + task_rows("d_ref", "input", ("m", "rad"), "reference displacement / angle", "d_ref")
            + array("xa_m", 8, "input", "m", "measured actuator displacement", 0.0)
            + array("aa_m", 8, "input", "m/s2", "measured actuator acceleration", 0.0)
            + array("pL", 8, "input", "Pa", "actuator load pressure", 0.0)
            + output_rows("u", 8, "V", "valve command", "o_u"))

    # the controller lives in the adapter's array, which the FMU's binary steps with the compiled
    # kernel (ShakeSlave.compiled_step); the inputs are views of their slots there
    IO_SIZE = K.IO_SIZE
    IO_NUMPY = True
    C_STEP = K.sixdof_control_step_c
    SAMPLED_OUTPUTS = slice(K.U, K.U + 8)
    #: input attribute -> (first slot, count)
    _INPUT_SLOTS = {"a_ref": (K.A_REF, 6), "v_ref": (K.V_REF, 6), "d_ref": (K.D_REF, 6), "xa_m": (K.XA_M, 8),
                    "aa_m": (K.AA_M, 8), "pL": (K.PL_IN, 8)}

    def __init__(self, **kwargs):
        self._io, self._io_made = np.zeros(K.IO_SIZE), True
        for name, (k, n) in self._INPUT_SLOTS.items():
            setattr(self, name, self._io[k:k + n])
        super().__init__(**kwargs)

    def setup(self):
        from ..control.sixdof import SixDofModel
        self.plant = SixDofModel(platform_params(self), actuator_model_params(self))
        super().setup()

    def sample(self):
        self.ctrl.sample()

    def _u(self):
        return self._io[K.U:K.U + 8]

    def compiled_io(self):
        slots = {}
        for v in self.VARIABLES:
            base, _, k = (v.attr or "").partition("[")
            if v.causality == "input" and base in self._INPUT_SLOTS:
                slots[v.name] = self._INPUT_SLOTS[base][0] + int(k[:-1])
        slots.update((f"u[{k + 1}]", K.U + k) for k in range(8))
        return self._io, slots

    def compiled_flags(self, flags, t, h):
        if flags == K.NEED_PYTHON:  # (nothing was done) the first sample, or a step of another rate
            SampledControllerSlave.step(self, t, h)
        elif flags:
            self.ctrl.check(flags)
