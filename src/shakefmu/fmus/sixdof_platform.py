"""SixDofPlatform FMU: rigid 6-DOF table on eight actuators, kinematics, end stops, sensors."""
import numpy as np
from pythonfmu import DefaultExperiment

from shakefmu.errors import LimitError
from shakefmu.fmi.runtime import ShakeSlave, Var, array, extrapolation_row, grouped_outputs, noise_period_row
from shakefmu.fmus.sixdof_common import output_rows, platform_params, platform_rows, task_rows
from shakefmu.models import sixdof as S
from shakefmu.models.sensors import NOISE_A, NOISE_X, SensorBank, draw_pending
from shakefmu.models.sixdof import SixDofParams, SixDofPlatform as Model, static_forces

_D = SixDofParams()
#: the inputs start at the forces that hold the default table at rest, so that the FMU run alone
#: (fmpy simulate, no input file) stays put instead of falling onto its end stops
_F0 = [float(f) for f in static_forces(_D)]
_F = tuple(f"F[{i + 1}]" for i in range(8))


class SixDofPlatform(ShakeSlave):
    """Rigid platform (table + load with offset centre of gravity) on eight actuators (ADC paper Table 1)."""

    author = "shakefmu"
    description = ("6-DOF table: Newton-Euler rigid body on eight actuators; actuator forces in, pose, "
                   "task-space motion and actuator kinematics out")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=2.5e-4)
    EXTRAPOLATED = _F
    # the model keeps its forces, outputs, state and sensor noise in one array, which the FMU's
    # binary steps with the compiled kernel (ShakeSlave.compiled_step)
    IO_SIZE = S.IO_SIZE
    C_STEP = S.platform6_step_c
    C_OUTPUTS = S.platform6_outputs_c

    VARIABLES = (
        platform_rows(extra_scalars=[("k_stop", "N/m", "end-stop contact stiffness"),
                                     ("c_stop", "N.s/m", "end-stop contact damping"),
                                     ("g", "m/s2", "gravitational acceleration (along -z)"),
                                     ("h_max", "s", "largest internal integration step")])
        + [Var("noise_xa", "parameter", "m", "actuator displacement sensor noise (RMS)", NOISE_X),
           Var("noise_aa", "parameter", "m/s2", "actuator accelerometer noise (RMS)", NOISE_A),
           Var("seed", "parameter", "", "noise seed", 1, "Integer"),
           noise_period_row(),
           Var("halt_on_end_stop", "parameter", "", "an end-stop hit ends the run with an error (else a warning)",
               True, "Boolean")]
        + [extrapolation_row()]
        + array("F", 8, "input", "N", "actuator force (positive extends the actuator)", _F0)
        + task_rows("q", "output", ("m", "rad"), "control point position / platform angle", "o_q")
        + task_rows("v", "output", ("m/s", "rad/s"), "control point velocity / angular velocity", "o_v")
        + task_rows("a", "output", ("m/s2", "rad/s2"), "control point acceleration / angular acceleration",
                    "o_a", depends=_F)
        + output_rows("xa", 8, "m", "actuator displacement from the work-ready length", "o_xa")
        + output_rows("va", 8, "m/s", "actuator velocity", "o_va")
        + output_rows("aa", 8, "m/s2", "actuator acceleration", "o_aa", depends=_F)
        + output_rows("xa_m", 8, "m", "measured actuator displacement", "o_xam")
        + output_rows("aa_m", 8, "m/s2", "measured actuator acceleration", "o_aam", depends=_F)
        + [Var("F_stop", "output", "N", "largest end-stop contact force", attr="o_fstop"),
           Var("F_static", "calculatedParameter", "N", "largest actuator force holding the table at rest",
               attr="o_fstatic")]
    )

    def __init__(self, **kwargs):
        # the array from the start (a numpy array on both paths: the uncompiled kernels take views
        # of it), the inputs F[1..8] a view of its first eight slots
        self._io, self._io_made = np.zeros(S.IO_SIZE), True
        self.F = self._io[S.F_IN:S.F_IN + 8]
        super().__init__(**kwargs)

    def setup(self):
        io = self.model_array()
        self.model = Model(platform_params(self), io=io)
        self.s_xa = SensorBank(8, self.noise_xa, 0.0, self.seed, "SixDofPlatform displacement sensors",
                               store=(io, S.NX, S.KX, S.BX))
        self.s_aa = SensorBank(8, self.noise_aa, 0.0, int(self.seed) + 7919, "SixDofPlatform accelerometers",
                               store=(io, S.NA, S.KA, S.BA))
        io[S.NOISE_DT], io[S.RMS_X], io[S.RMS_A] = self.noise_dt, self.s_xa.noise_rms, self.s_aa.noise_rms
        io[S.HALT], io[S.PENDING] = float(bool(self.halt_on_end_stop)), 0.0
        self.s_xa.sample()
        self.s_aa.sample()
        self.noise_index = 0
        self.model.refresh()

    noise_index = property(lambda self: int(self._io[S.NOISE_I]),
                           lambda self, n: self._io.__setitem__(S.NOISE_I, float(n)),
                           doc="noise samples drawn so far (shakefmu.models.sensors.draw_noise)")

    def _signals(self):
        # every output, from the array: one get_real brings it up to date once
        self.model.refresh()
        return self._io[S.O_Q:S.O_Q + S.N_OUT]

    o_fstatic = property(lambda self: float(np.max(np.abs(self.model.static_forces()))) if self._ready else 0.0)

    def step(self, t, h):
        self.compiled_flags(self.model.step_held(t, h), t, h)

    def compiled_io(self):
        slots = {f: S.F_IN + i for i, f in enumerate(_F)}
        slots.update((n, S.O_Q + k) for k, n in enumerate(_SIGNAL_NAMES))
        return self._io, slots

    def compiled_flags(self, flags, t, h):
        m, io = self.model, self._io
        if flags & S.END_STOP:
            xa = io[S.O_XA:S.O_XA + 8]
            i = int(np.argmax(np.abs(xa)))
            msg = (f"end stop hit at t={t + h:.4f} s (actuator {i + 1} displacement {xa[i]:.4f} m, stroke "
                   f"+-{m.stop.half_stroke:.4f} m)")
            if self.halt_on_end_stop:
                raise LimitError(msg + "; set halt_on_end_stop=false to run on")
            self.warn_once(f"stop{m.stop_hits}" if m.stop_hits <= 3 else "stop-many", msg)
        if flags & S.NOISE_DUE:  # a block ran out: the rest drawn here, as the compiled step would
            draw_pending(io, S.PENDING, (self.s_xa, self.s_aa))
            m.refresh()

    def get_model_state(self):
        return {"plant": self.model.get_state(), "xa": self.s_xa.get_state(), "aa": self.s_aa.get_state(),
                "noise_index": self.noise_index}

    def set_model_state(self, s):
        self.model.set_state(s["plant"])
        self.s_xa.set_state(s["xa"])
        self.s_aa.set_state(s["aa"])
        self.noise_index = int(s["noise_index"])
        self.model.refresh()


#: the signal outputs, in the order of :meth:`SixDofPlatform._signals` (F_stop last)
_SIGNALS = [("o_q", 6), ("o_v", 6), ("o_a", 6), ("o_xa", 8), ("o_va", 8), ("o_aa", 8), ("o_xam", 8), ("o_aam", 8)]
#: their variable names, in that order (the array's output slots, from io[O_Q] on)
_SIGNAL_NAMES = grouped_outputs(SixDofPlatform, SixDofPlatform._signals,
                                [f"{a}{k}" for a, n in _SIGNALS for k in range(n)] + ["o_fstop"])

