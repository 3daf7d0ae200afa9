"""SixDofMotion FMU: the 6-DOF table's reference -- a three-component record, or a test signal on one
DOF or on all six at once (independent random signals, for a MIMO FRF estimate from one run).

Each component is processed like GroundMotion's (baseline correction, band limit, drift-free
acceleration / velocity / displacement triple), then one common factor scales all of them to the
table's limits, so a multi-component record keeps its proportions.
"""
import math

import numpy as np
from pythonfmu import DefaultExperiment

from shakefmu.errors import ConfigurationError, LimitError
from shakefmu.fmi.runtime import Var, grouped_outputs, reference_rows
from shakefmu.fmus.common import ReferenceSlave
from shakefmu.fmus.sixdof_common import DOFS, task_rows
from shakefmu.signals import test_signals
from shakefmu.signals.at2 import G, read_at2
from shakefmu.signals.drive import SIXDOF
from shakefmu.signals.reference import make_reference

SIGNALS = {0: "records", 1: "band-limited random", 2: "sine"}


class SixDofMotion(ReferenceSlave):
    """Reference triple for the six task-space DOFs of the 6-DOF table."""

    author = "shakefmu"
    description = "6-DOF reference: three-component record (X, Y, Z) or a test signal on one DOF"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=5e-4)

    VARIABLES = (
        [Var("record_x", "parameter", "", "AT2 record for X (path or bundled name; empty: none)",
             "kobe_1995_RSN1106_KJM000.AT2", "String"),
         Var("record_y", "parameter", "", "AT2 record for Y", "kobe_1995_RSN1106_KJM090.AT2", "String"),
         Var("record_z", "parameter", "", "AT2 record for Z (empty: vertical_ratio x the X record)", "", "String"),
         Var("vertical_ratio", "parameter", "1", "Z as this fraction of the X record when record_z is empty "
             "(a stand-in for a vertical component; 0 = no Z motion)", 0.0),
         Var("signal", "parameter", "", "0 records, 1 band-limited random, 2 sine", 0, "Integer"),
         Var("drive", "parameter", "", "drive file (shakefmu iterate) played as is instead of the records or "
             "signal; empty: none", "", "String"),
         Var("dof", "parameter", "", "DOF a test signal drives (1..6 = X, Y, Z, Rx, Ry, Rz; 0 = all six at once, "
             "DOF k with seed + k - 1)", 1, "Integer"),
         Var("rot_amplitude", "parameter", "", "test-signal amplitude of the rotations when dof = 0 [rad/s2]", 1.0)]
        + reference_rows(1.0, 60.0, "", "test-signal amplitude [m/s2 | rad/s2] (RMS for random)")
        + [Var("stroke_limit", "parameter", "m", "peak translation allowed", 0.05),
           Var("vel_limit", "parameter", "m/s", "peak translational velocity allowed", 0.15),
           Var("acc_limit", "parameter", "m/s2", "peak translational acceleration allowed", 2.0 * G),
           Var("rot_limit", "parameter", "rad", "peak rotation allowed", 0.04),
           Var("rot_vel_limit", "parameter", "rad/s", "peak angular velocity allowed", 0.15),
           Var("rot_acc_limit", "parameter", "rad/s2", "peak angular acceleration allowed", 20.0),
           Var("preview", "parameter", "s", "how far ahead the *_pre outputs see the reference (the controller's "
               "tracking delay, which the design derives; 0..1 s)", 0.0)]
        + task_rows("a_ref", "output", ("m/s2", "rad/s2"), "reference acceleration", "o_a")
        + task_rows("v_ref", "output", ("m/s", "rad/s"), "reference velocity", "o_v")
        + task_rows("d_ref", "output", ("m", "rad"), "reference displacement / angle", "o_d")
        + task_rows("a_pre", "output", ("m/s2", "rad/s2"), "reference acceleration 'preview' s ahead", "o_ap")
        + task_rows("v_pre", "output", ("m/s", "rad/s"), "reference velocity 'preview' s ahead", "o_vp")
        + task_rows("d_pre", "output", ("m", "rad"), "reference displacement / angle 'preview' s ahead", "o_dp")
        + [Var("factor", "calculatedParameter", "1", "total amplitude factor applied", attr="o_factor"),
           Var("duration", "calculatedParameter", "s", "length of the reference incl. rest", attr="o_dur")]
    )

    def _limits(self, k):
        names = ("stroke_limit", "vel_limit", "acc_limit") if k < 3 else ("rot_limit", "rot_vel_limit", "rot_acc_limit")
        vals = [float(getattr(self, n)) for n in names]
        for n, v in zip(names, vals):
            if not (math.isfinite(v) and v > 0):
                raise ConfigurationError(f"SixDofMotion: parameter '{n}' must be > 0, got {v}")
        return names, vals

    def setup(self):
        sig = int(self.signal)
        if sig not in SIGNALS:
            raise ConfigurationError(f"SixDofMotion: parameter 'signal' must be one of {sorted(SIGNALS)}, got {sig}")
        common = dict(fs=self.fs, f_hp=self.f_hp, f_lp=self.f_lp, pre=self.pre, post=self.post, limits=None)
        refs = [None] * 6
        drive = str(self.drive).strip()
        if drive:
            refs = self.play_drive(drive, SIXDOF).references()
        elif sig == 0:
            recs = {}
            for k, attr in enumerate(("record_x", "record_y", "record_z")):
                name = str(getattr(self, attr)).strip()
                if name:
                    recs[k] = (read_at2(self.record_path(name)), 1.0)
            ratio = float(self.vertical_ratio)
            if not (math.isfinite(ratio) and ratio >= 0):
                raise ConfigurationError(f"SixDofMotion: parameter 'vertical_ratio' must be >= 0, got {ratio}")
            if 2 not in recs and ratio > 0 and 0 in recs:
                recs[2] = (recs[0][0], ratio)
            if not recs:
                raise ConfigurationError("SixDofMotion: no record given (record_x, record_y and record_z are empty)")
            for k, (rec, r) in recs.items():
                refs[k] = make_reference(rec.acc, rec.dt, name=rec.name, scale=self.scale * r, **common)
        else:
            dof = int(self.dof)
            if not 0 <= dof <= 6:
                raise ConfigurationError(f"SixDofMotion: parameter 'dof' must be 0..6, got {dof}")
            fs = float(self.fs)
            rot = float(self.rot_amplitude)
            if dof == 0 and not (math.isfinite(rot) and rot >= 0):
                raise ConfigurationError(f"SixDofMotion: parameter 'rot_amplitude' must be >= 0, got {rot}")
            for k in range(6) if dof == 0 else (dof - 1,):
                amp = float(self.amplitude) if dof or k < 3 else rot
                if sig == 1:  # independent seeds: uncorrelated inputs make the 6x6 input spectrum invertible
                    acc = test_signals.band_limited_random(self.length, fs, self.f0, self.f1, amp,
                                                           int(self.seed) + (k if dof == 0 else 0))
                else:
                    acc = test_signals.sine(self.length, fs, self.freq, amp)
                refs[k] = make_reference(acc, 1.0 / fs, name=SIGNALS[sig], **common)
        # one factor for every component, from the tightest limit
        factor, which = 1.0, ""
        for k, ref in enumerate(refs):
            if ref is None:
                continue
            names, lims = self._limits(k)
            for n, lim, sig_ in zip(names, lims, (ref.disp, ref.vel, ref.acc)):
                peak = float(np.max(np.abs(sig_)))
                if peak > 0 and lim / peak < factor:
                    factor, which = lim / peak, f"{DOFS[k]} {n}"
        if drive:  # played as is: a drive is already in the table's units
            if factor < 1.0:
                self.warn_once("drive", f"the drive exceeds the table's {which} (by {1 / factor:.4f} x)")
            factor = 1.0
        elif factor < 1.0:
            if not self.auto_scale:
                raise LimitError(f"SixDofMotion: the motion exceeds the table's {which}; scale by {factor:.4f} or "
                                 "less, or enable auto_scale")
            for ref in refs:
                if ref is not None:
                    ref.acc *= factor
                    ref.vel *= factor
                    ref.disp *= factor
                    ref.factor *= factor
            self.log(f"{self.instance_name}: reference scaled by {factor:.4f} to fit the table's {which}")
        self.refs = refs
        self.factor_applied = factor * (float(self.scale) if sig == 0 and not drive else 1.0)
        if not (math.isfinite(self.preview) and 0.0 <= self.preview <= 1.0):
            raise ConfigurationError(f"SixDofMotion: parameter 'preview' must be in [0, 1] s, got {self.preview}")
        self.make_array(refs, float(self.preview))

    o_factor = property(lambda self: self.factor_applied if self._ready else 1.0)
    o_dur = property(lambda self: max(r.duration for r in self.refs if r is not None) if self._ready else 0.0)


#: the outputs in the order of the array's (ReferenceSlave.compiled_io)
SixDofMotion.OUTPUT_NAMES = grouped_outputs(
    SixDofMotion, SixDofMotion._outputs, [f"{a}{k}" for a in ("o_a", "o_v", "o_d", "o_ap", "o_vp", "o_dp") for k in range(6)])
