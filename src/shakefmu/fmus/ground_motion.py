"""GroundMotion FMU: plays a ground-motion record or a test signal as a reference triple.

The reference is known in advance, so it is also offered ``preview`` s ahead: a controller whose
feed-forward filters are (nearly) a pure delay in the band takes that delay back exactly.
"""
import math

from pythonfmu import DefaultExperiment

from shakefmu.errors import ConfigurationError
from shakefmu.fmi.runtime import Var, grouped_outputs, reference_rows
from shakefmu.fmus.common import ReferenceSlave
from shakefmu.signals import test_signals
from shakefmu.signals.at2 import read_at2
from shakefmu.signals.drive import UNIAXIAL
from shakefmu.signals.reference import Reference, TableLimits, make_reference

_L = TableLimits()
SIGNALS = {0: "record", 1: "band-limited random", 2: "sine", 3: "sweep"}


class GroundMotion(ReferenceSlave):
    """Reference source: AT2 record or test signal, baseline-corrected and scaled to the table."""

    author = "shakefmu"
    description = "Reference acceleration, velocity and displacement from a record or test signal"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=5e-4)

    VARIABLES = [
        Var("record", "parameter", "", "AT2 file path, or the name of a record bundled in the FMU",
            "kobe_1995_RSN1106_KJM000.AT2", "String"),
        Var("signal", "parameter", "", "0 record, 1 band-limited random, 2 sine, 3 sweep", 0, "Integer"),
        Var("drive", "parameter", "", "drive file (shakefmu iterate) played as is instead of the record or "
            "signal; empty: none", "", "String"),
    ] + reference_rows(0.5, 30.0, "m/s2", "test-signal amplitude (RMS for random)") + [
        Var("stroke_limit", "parameter", "m", "peak displacement allowed", _L.stroke),
        Var("vel_limit", "parameter", "m/s", "peak velocity allowed", _L.velocity),
        Var("acc_limit", "parameter", "m/s2", "peak acceleration allowed", _L.acceleration),
        Var("preview", "parameter", "s", "how far ahead the *_pre outputs look (controllers' filter delay)", 0.0),
        Var("a_ref", "output", "m/s2", "reference table acceleration", attr="o_a"),
        Var("v_ref", "output", "m/s", "reference table velocity", attr="o_v"),
        Var("d_ref", "output", "m", "reference table displacement", attr="o_d"),
        Var("a_pre", "output", "m/s2", "reference acceleration 'preview' s ahead", attr="o_ap"),
        Var("v_pre", "output", "m/s", "reference velocity 'preview' s ahead", attr="o_vp"),
        Var("d_pre", "output", "m", "reference displacement 'preview' s ahead", attr="o_dp"),
        Var("factor", "calculatedParameter", "1", "total amplitude factor applied", attr="o_factor"),
        Var("duration", "calculatedParameter", "s", "length of the reference incl. rest", attr="o_dur"),
    ]

    def setup(self):
        sig = int(self.signal)
        if sig not in SIGNALS:
            raise ConfigurationError(f"GroundMotion: parameter 'signal' must be one of {sorted(SIGNALS)}, got {sig}")
        lim = TableLimits(self.stroke_limit, self.vel_limit, self.acc_limit).validate()
        common = dict(fs=self.fs, f_hp=self.f_hp, f_lp=self.f_lp, pre=self.pre, post=self.post,
                      scale=self.scale, limits=lim, auto_scale=bool(self.auto_scale))
        drive = str(self.drive).strip()
        if drive:
            d = self.play_drive(drive, UNIAXIAL)
            self.ref = d.references()[0] or Reference(fs=d.fs, acc=d.acc[:, 0], vel=d.vel[:, 0], disp=d.disp[:, 0])
            over = lim.exceeded_by(self.ref)
            if over:
                self.warn_once("drive", f"the drive exceeds the table's {over}")
        elif sig == 0:
            rec = read_at2(self.record_path(self.record))
            self.ref = make_reference(rec.acc, rec.dt, name=rec.name, **common)
            src = rec.name
        else:
            fs = float(self.fs)
            if sig == 1:
                acc = test_signals.band_limited_random(self.length, fs, self.f0, self.f1, self.amplitude, self.seed)
            elif sig == 2:
                acc = test_signals.sine(self.length, fs, self.freq, self.amplitude)
            else:
                acc = test_signals.sweep(self.length, fs, self.f0, self.f1, self.amplitude)
            self.ref = make_reference(acc, 1.0 / fs, name=SIGNALS[sig], **common)
            src = SIGNALS[sig]
        if not drive and self.ref.limited_by:
            self.log(f"{self.instance_name}: {src} scaled by {self.ref.limit_factor:.4f} to fit the table's "
                     f"{self.ref.limited_by} limit (total factor {self.ref.factor:.4f})")
        if not (math.isfinite(self.preview) and 0.0 <= self.preview <= 1.0):
            raise ConfigurationError(f"GroundMotion: parameter 'preview' must be in [0, 1] s, got {self.preview}")
        self.make_array([self.ref], self.preview)
    o_factor = property(lambda self: self.ref.factor if self._ready else 1.0)
    o_dur = property(lambda self: self.ref.duration if self._ready else 0.0)


#: the outputs in the order of the array's (ReferenceSlave.compiled_io)
GroundMotion.OUTPUT_NAMES = grouped_outputs(GroundMotion, GroundMotion._outputs,
                                            ["o_a", "o_v", "o_d", "o_ap", "o_vp", "o_dp"])
