"""Bases shared by several adapters (bundled into every FMU, so it imports relatively): the reference
sources' (:class:`ReferenceSlave`) and the sampled controllers' (:class:`SampledControllerSlave`,
with the sample-period and load-pressure compensation rows they carry)."""
import math
import operator
import os

from ..errors import ConfigurationError
from ..control.lti import SAMPLED_DT, SAMPLED_MADE, SAMPLED_TS, sample_due
from ..control.valve import delta_p_compensation
from ..models.hydraulics import ActuatorParams
from ..fmi.runtime import ShakeSlave, Var, grouped_outputs, tuple_getter
from ..signals.drive import read_drive
from ..signals.reference import R_T, reference_array, reference_outputs, reference_seeker, reference_step_c


#: the sample-period row every controller adapter carries (SampledControllerSlave)
SAMPLE_PERIOD_VARIABLES = [
    Var("Ts", "parameter", "s", "control period; 0: the communication step. With Ts > 0 the controller "
        "samples at the multiples of Ts and holds its outputs in between, so a master may step it faster "
        "(a Jacobi master then passes the command on after one short step, not one control period)", 0.0),
]

_A = ActuatorParams()

#: the load-pressure compensation rows every controller adapter carries (shakefmu.control.valve);
#: their defaults are the default actuator's
DELTA_P_VARIABLES = [
    Var("dp_comp", "parameter", "", "compensate the valve flow for the load pressure", False, "Boolean"),
    Var("Ps", "parameter", "Pa", "supply pressure (for dp_comp)", _A.Ps),
    Var("Pr", "parameter", "Pa", "return pressure (for dp_comp)", _A.Pr),
    Var("pL", "input", "Pa", "measured actuator load pressure (for dp_comp)", 0.0),
    # the valve the pressure is led by (shakefmu.control.valve.pressure_lead)
    Var("dp_lead", "parameter", "", "dp_comp leads the measured pressure by the valve's dynamics: 0 no lead, "
        "1 a first-order valve (valve_tau), 2 a second-order one (valve_f, valve_zeta)", _A.valve_order, "Integer"),
    Var("valve_tau", "parameter", "s", "servo-valve time constant (dp_lead = 1)", _A.tau),
    Var("valve_f", "parameter", "Hz", "servo-valve natural frequency (dp_lead = 2)", _A.f_v),
    Var("valve_zeta", "parameter", "1", "servo-valve damping ratio (dp_lead = 2)", _A.zeta_v),
]


class ReferenceSlave(ShakeSlave):
    """Base of the reference sources (GroundMotion, SixDofMotion): outputs looked up at the current time
    by the subclass's ``_seek(t)``, so the time is the whole state; records found by path or bundled."""

    def record_path(self, rec):
        """``rec`` as given if it is a file, else the record of that name bundled in the FMU."""
        rec = str(rec)
        if os.path.isfile(rec):
            return rec
        bundled = os.path.join(self.resources or "", "records", os.path.basename(rec))
        if os.path.isfile(bundled):
            return bundled
        raise ConfigurationError(f"{type(self).__name__}: record file not found: {rec!r} (neither a path nor "
                                 "a record bundled in the FMU)")

    def play_drive(self, path, dofs):
        """The drive file ``path`` read for ``dofs`` (:mod:`shakefmu.signals.drive`), said in the log."""
        d = read_drive(path, dofs)
        made = f", iteration {d.meta['iteration']} for {d.meta.get('record', '?')}" if "iteration" in d.meta else ""
        self.log(f"{self.instance_name}: playing the drive {path} ({d.acc.shape[0] / d.fs:g} s at {d.fs:g} Hz{made})")
        return d

    C_STEP = reference_step_c

    def make_array(self, refs, preview):
        """Keep the references ``refs`` (one a channel, None for none) and their outputs in an array
        (:func:`shakefmu.signals.reference.reference_array`), which the FMU's binary steps with no
        Python (ShakeSlave.compiled_step); the outputs are then those at t = 0."""
        self._io = reference_array(refs, preview)
        self._seek_k = reference_seeker()
        self._out0, self._out1 = reference_outputs(self._io)
        self._seek(0.0)

    def _seek(self, t):
        self._seek_k(t, self._io)

    @property
    def t(self):
        return float(self._io[R_T])

    def _outputs(self):
        return self._io[self._out0:self._out1]

    def compiled_io(self):
        slots = {name: self._out0 + k for k, name in enumerate(self.OUTPUT_NAMES)}
        return self._io, slots

    def compiled_flags(self, flags, t, h):
        pass  # a look-up has nothing to report

    def step(self, t, h):
        self._seek(t + h)

    def get_model_state(self):
        return {"t": self.t}

    def set_model_state(self, s):
        self._seek(float(s["t"]))

    def is_finite(self):
        return True  # no continuous state: the outputs are table look-ups


class SampledControllerSlave(ShakeSlave):
    """Base of the controller adapters: a sampled controller (``self.ctrl``) discretized for the rate
    of its first step, which must stay fixed. Subclasses provide :meth:`make_controller` and
    :meth:`sample`; ``setup`` must call ``super().setup()``. One kept in the adapter's array sets
    ``SAMPLED_OUTPUTS``, the slice of its outputs there."""

    SAMPLED_OUTPUTS = slice(0, 0)

    NAME = "controller"

    #: control period used to check the parameters at initialization [s]; the real one is the
    #: first step's
    PROBE_DT = 5e-4

    def setup(self):
        self.ctrl = None
        self.dt = None
        if not (self.Ts >= 0.0 and math.isfinite(self.Ts)):
            raise ConfigurationError(f"{self.NAME}: parameter 'Ts' must be >= 0 s (0: the communication step), "
                                     f"got {self.Ts}")
        # refuse bad parameters while initializing; the controller made for the check is the one the
        # first step takes when its period is the same (a controller costs tens of ms to make)
        self._probe_dt = self.Ts or self.PROBE_DT
        self._probe = self.make_controller(self._probe_dt)

    def make_controller(self, h):
        """Return the controller for the control period ``h`` [s]."""
        raise NotImplementedError

    def sample(self):
        """One control sample from the current inputs."""
        raise NotImplementedError

    def _make(self, h):
        probe, self._probe = self._probe, None
        self.ctrl = probe if probe is not None and h == self._probe_dt else self.make_controller(h)
        self.dt = h
        if self.IO_SIZE:  # a controller kept in the adapter's array: made, and for this period
            io = self._io
            io[SAMPLED_MADE], io[SAMPLED_TS], io[SAMPLED_DT] = 1.0, float(self.Ts), float(h)

    def delta_p(self, h):
        """The load-pressure compensation the parameters ask for at the control period ``h`` [s]
        (None when off)."""
        return delta_p_compensation(self.dp_comp, self.Ps, self.Pr, h, self.dp_lead, self.valve_tau, self.valve_f,
                                    self.valve_zeta)

    def step(self, t, h):
        Ts = self.Ts
        if self.ctrl is None:
            if Ts > 0.0:
                ratio = Ts / h
                if abs(ratio - round(ratio)) > 1e-6 or ratio < 1.0 - 1e-9:
                    raise ConfigurationError(f"{self.NAME}: the control period Ts={Ts} s must be a whole multiple "
                                             f"of the communication step ({h} s)")
            self._make(Ts if Ts > 0.0 else h)
        due = sample_due(t, h, Ts, self.dt)
        if due < 0:
            raise ConfigurationError(f"{self.NAME} runs at a fixed rate: step changed from {self.dt} s to {h} s")
        if due:
            self.sample()

    @classmethod
    def controller_outputs(cls, pairs):
        """Output properties read from the controller's attributes in one get_real call.

        Parameters
        ----------
        pairs : list of (str, str)
            (the variable row's ``attr``, the controller attribute), in any order.
        """
        names = [c for _, c in pairs]
        zeros = (0.0,) * len(names)
        get = tuple_getter(names, operator.attrgetter)

        def source(self):
            c = self.ctrl
            return zeros if c is None else get(c)
        grouped_outputs(cls, source, [a for a, _ in pairs])

    def get_model_state(self):
        return {"dt": self.dt, "ctrl": self.ctrl.get_state() if self.ctrl else None}

    def set_model_state(self, s):
        if s["dt"] is None:
            self.ctrl, self.dt = None, None
            if self.IO_SIZE:  # not made: no sample, outputs at zero
                self._io[SAMPLED_MADE] = 0.0
                self._io[self.SAMPLED_OUTPUTS] = 0.0
        else:
            self._make(s["dt"])
            self.ctrl.set_state(s["ctrl"])

    def is_finite(self):
        return True  # a sampled controller with a bounded (saturated) output
