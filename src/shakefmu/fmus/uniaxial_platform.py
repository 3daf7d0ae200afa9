"""UniaxialPlatform FMU: table on guides + base support + end stops + sensors."""
from dataclasses import fields

from pythonfmu import DefaultExperiment

from shakefmu.errors import LimitError
from shakefmu.fmi.runtime import ShakeSlave, Var, extrapolation_row, grouped_outputs, noise_period_row
from shakefmu.models.sensors import NOISE_A, NOISE_X, Sensor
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
        self.model = Model(UniaxialParams(**vals))
        self.s_xa = Sensor(self.noise_xa, self.res_xa, self.seed, "UniaxialPlatform displacement sensor")
        self.s_at = Sensor(self.noise_at, self.res_at, int(self.seed) + 7919, "UniaxialPlatform accelerometer")
        self.s_xa.sample()
        self.s_at.sample()
        self.noise_index = 0

    # Outputs in two groups, each evaluated once per get_real however many of its values are read:
    # the state's (no feedthrough) and the accelerations (fed through from Fa and Fs)
    def _state_outputs(self):
        m = self.model
        xa, va = m.xa, m.va
        return m.xt, m.vt, m.xb, m.vb, xa, va, self.s_xa.read(xa), m.stop.force(xa, va)

    def _acc_outputs(self):
        at = self.model.accelerations(self.Fa, self.Fs)[0]
        return at, self.s_at.read(at)

    def step(self, t, h):
        m = self.model
        hits = m.stop_hits
        m.step(h, self.Fa, self.Fs)
        if m.stop_hits > hits and self.halt_on_end_stop:
            # a table on its stops is a failed test, not a result: say where and stop the run
            raise LimitError(f"end stop hit at t={t + h:.4f} s (actuator displacement {m.xa:.4f} m, stroke "
                             f"+-{m.stop.half_stroke:.4f} m, contact force {m.stop_force:.4g} N); set "
                             "halt_on_end_stop=false to run on")
        if m.stop_hits > hits:
            self.warn_once(f"stop{m.stop_hits}" if m.stop_hits <= 3 else "stop-many",
                           f"t={t + h:.4f} s: end stop hit (actuator displacement {m.xa:.4f} m, "
                           f"stroke +-{m.stop.half_stroke:.4f} m)")
        for _ in range(self.noise_draws(t + h)):
            self.s_xa.sample()
            self.s_at.sample()

    def get_model_state(self):
        return {"plant": self.model.get_state(), "xa": self.s_xa.get_state(), "at": self.s_at.get_state(),
                "noise_index": self.noise_index}

    def set_model_state(self, s):
        self.model.set_state(s["plant"])
        self.s_xa.set_state(s["xa"])
        self.s_at.set_state(s["at"])
        self.noise_index = int(s["noise_index"])

    def is_finite(self):
        return self.model.is_finite()


grouped_outputs(UniaxialPlatform, UniaxialPlatform._state_outputs,
                ["o_xt", "o_vt", "o_xb", "o_vb", "o_xa", "o_va", "o_xa_m", "o_fstop"])
grouped_outputs(UniaxialPlatform, UniaxialPlatform._acc_outputs, ["o_at", "o_at_m"])
