from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Faulty(Fmi2Slave):
    """A third-party stand-in: y = gain * u, raising in do_step once t >= fail_at."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.gain = 1.0
        self.fail_at = 1e9
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability="tunable"))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter, variability="tunable"))

    def do_step(self, t, dt):
        if t >= self.fail_at - 1e-12:
            raise RuntimeError(f"sensor cable cut at t={t}")
        self.y = self.gain * self.u
        return True
