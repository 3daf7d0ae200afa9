"""UniaxialPlatform FMU: table on guides + base support + end stops + sensors."""
from dataclasses import fields

from pythonfmu import DefaultExperiment

from shakefmu.errors import LimitError
from shakefmu.fmi.runtime import ShakeSlave, Var, extrapolation_row, grouped_outputs, noise_period_row
from shakefmu.models import uniaxial as U
from shakefmu.models.sensors import NOISE_A, NOISE_X, Sensor, draw_pending
from shakefmu.models.uniaxial import UniaxialParams, UniaxialPlatform as Model

_D = UniaxialParams()
_PARAMS = [
    ("mt", "kg", "table + piston rod mass"),
    ("ct", "N.s/m", "guide viscous damping"),
    ("Fc", "N", "guide Coulomb friction"),
    ("v_eps", "m/s", "velocity that smooths the Coulomb friction"),
    ("mb", "kg", "base support (reaction) mass"),
    ("kb", "N/m", "base support stiffness"),
    ("cb", "N.s/m", "base support damping"),
    ("stroke", "m", "total actuator stroke; end stops at +-stroke/2"),
    ("k_stop", "N/m", "end-stop contact stiffness"),
    ("c_stop", "N.s/m", "end-stop contact damping"),
    ("h_max", "s", "largest internal integration step"),
]


class UniaxialPlatform(ShakeSlave):
    """Uniaxial shake table with a compliant base (Nakata 2010 eqs. 4-6) and noisy sensors."""

    author = "shakefmu"
    description = "Uniaxial table + base support; actuator force in, motion and measurements out"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-4)
    EXTRAPOLATED = ("Fa", "Fs")
    # the model keeps its forces, outputs, state and sensor noise in one array, which the FMU's
    # binary steps with the compiled kernel (ShakeSlave.compiled_step)
    IO_INPUTS = {"Fa": U.FA, "Fs": U.FS}
    IO_SIZE = U.IO_SIZE
    C_STEP = U.platform_step_c
    C_OUTPUTS = U.platform_outputs_c

    VARIABLES = (
        [Var(n, "parameter", u, d, getattr(_D, n)) for n, u, d in _PARAMS]
        + [Var("noise_xa", "parameter", "m", "displacement sensor noise (RMS)", NOISE_X),
           Var("noise_at", "parameter", "m/s2", "accelerometer noise (RMS)", NOISE_A),
           Var("res_xa", "parameter", "m", "displacement quantization step (0 = none)", 0.0),
           Var("res_at", "parameter", "m/s2", "acceleration quantization step (0 = none)", 0.0),
           Var("seed", "parameter", "", "noise seed", 1, "Integer"),
           noise_period_row(),
           Var("halt_on_end_stop", "parameter", "", "an end-stop hit ends the run with an error (else a warning)",
               True, "Boolean"),
           extrapolation_row(),
           Var("Fa", "input", "N", "actuator force on the table", 0.0),
           Var("Fs", "input", "N", "specimen base shear on the table", 0.0),
           Var("xt", "output", "m", "table displacement", attr="o_xt"),
           Var("vt", "output", "m/s", "table velocity", attr="o_vt"),
           Var("at", "output", "m/s2", "table acceleration", depends=("Fa", "Fs"), attr="o_at"),
           Var("xb", "output", "m", "base support displacement", attr="o_xb"),
           Var("vb", "output", "m/s", "base support velocity", attr="o_vb"),
           Var("xa", "output", "m", "actuator displacement xt - xb", attr="o_xa"),
           Var("va", "output", "m/s", "actuator velocity vt - vb", attr="o_va"),
           Var("xa_m", "output", "m", "measured actuator displacement (noise, quantization)", attr="o_xa_m"),
           Var("at_m", "output", "m/s2", "measured table acceleration (noise, quantization)",
               depends=("Fa", "Fs"), attr="o_at_m"),
           Var("F_stop", "output", "N", "end-stop contact force on the table", attr="o_fstop")]
    )

    def setup(self):
        vals = {f.name: getattr(self, f.name) for f in fields(UniaxialParams)}
        io = self.model_array()
        self.model = Model(UniaxialParams(**vals), io=io)
        self.s_xa = Sensor(self.noise_xa, self.res_xa, self.seed, "UniaxialPlatform displacement sensor",
                           store=(io, U.NX, U.KX, U.BX))
        self.s_at = Sensor(self.noise_at, self.res_at, int(self.seed) + 7919, "UniaxialPlatform accelerometer",
                           store=(io, U.NA, U.KA, U.BA))
        io[U.NOISE_DT], io[U.RMS_X], io[U.RMS_A] = self.noise_dt, self.s_xa.noise_rms, self.s_at.noise_rms
        io[U.RES_X], io[U.RES_A], io[U.HALT] = self.s_xa.resolution, self.s_at.resolution, float(bool(self.halt_on_end_stop))
        io[U.PENDING] = 0.0
        self.s_xa.sample()
        self.s_at.sample()
        self.noise_index = 0
        self._out = self.model._outputs
        self._out(io)

    noise_index = property(lambda self: int(self._io[U.NOISE_I]),
                           lambda self, n: self._io.__setitem__(U.NOISE_I, float(n)),
                           doc="noise samples drawn so far (shakefmu.models.sensors.draw_noise)")

    # Outputs in two groups, each read from the array once per get_real however many of its values
    # are read: the state's (no feedthrough) and the accelerations (fed through from Fa and Fs)
    def _state_outputs(self):
        return self._io[U.XT_O:U.FST_O + 1]

    def _acc_outputs(self):
        io = self._io
        self._out(io)
        return io[U.AT_O], io[U.ATM_O]

    def step(self, t, h):
        self.compiled_flags(self.model.step_held(t, h), t, h)

    def compiled_io(self):
        return self._io, dict(self.IO_INPUTS, **{n: U.XT_O + k for k, n in enumerate(_OUTPUT_NAMES)})

    def compiled_flags(self, flags, t, h):
        m = self.model
        if flags & U.END_STOP and self.halt_on_end_stop:
            # a table on its stops is a failed test, not a result: say where and stop the run
            raise LimitError(f"end stop hit at t={t + h:.4f} s (actuator displacement {m.xa:.4f} m, stroke "
                             f"+-{m.stop.half_stroke:.4f} m, contact force {m.stop_force:.4g} N); set "
                             "halt_on_end_stop=false to run on")
        if flags & U.END_STOP:
            self.warn_once(f"stop{m.stop_hits}" if m.stop_hits <= 3 else "stop-many",
                           f"t={t + h:.4f} s: end stop hit (actuator displacement {m.xa:.4f} m, "
                           f"stroke +-{m.stop.half_stroke:.4f} m)")
        if flags & U.NOISE_DUE:  # a block ran out: the rest drawn here, as the compiled step would
            draw_pending(self._io, U.PENDING, (self.s_xa, self.s_at))
            self._out(self._io)

    def get_model_state(self):
        return {"plant": self.model.get_state(), "xa": self.s_xa.get_state(), "at": self.s_at.get_state(),
                "noise_index": self.noise_index}

    def set_model_state(self, s):
        self.model.set_state(s["plant"])
        self.s_xa.set_state(s["xa"])
        self.s_at.set_state(s["at"])
        self.noise_index = int(s["noise_index"])
        self._out(self._io)

    def is_finite(self):
        return self.model.is_finite()


#: the outputs' names, in the order of the array's slots from io[XT_O] on (the two groups' sources)
_OUTPUT_NAMES = (grouped_outputs(UniaxialPlatform, UniaxialPlatform._state_outputs,
                                 ["o_xt", "o_vt", "o_xb", "o_vb", "o_xa", "o_va", "o_xa_m", "o_fstop"])
                 + grouped_outputs(UniaxialPlatform, UniaxialPlatform._acc_outputs, ["o_at", "o_at_m"]))
