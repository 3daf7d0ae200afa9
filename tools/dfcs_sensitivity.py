"""Where ATTC's advantage over DFCS comes from: displacement-sensor noise and the DFCS loop gain.

Runs the uniaxial loop without FMI (shakefmu.studies.direct: the same model and controller classes)
on one record, for the shipped ATTC design and for DFCS designed from the same identified model at
several gain margins, with and without the displacement-sensor noise (both with the load-pressure
compensation of the shipped systems).

    python tools/dfcs_sensitivity.py [RECORD.AT2] [--seconds 25]
"""
import argparse
from pathlib import Path

from shakefmu.studies.direct import simulate_uniaxial
from shakefmu.control.dfcs import DFCS
from shakefmu.control.valve import DeltaPCompensation
from shakefmu.design.attc import design_attc
from shakefmu.design.dfcs import design_dfcs
from shakefmu.metrics.tracking import tracking_metrics
from shakefmu.models.hydraulics import ActuatorParams
from shakefmu.signals.at2 import read_at2
from shakefmu.signals.reference import TableLimits, make_reference
from shakefmu.catalogue import DEFAULT_RECORD, identified_model

REC = Path(__file__).resolve().parents[1] / "src" / "shakefmu" / "data" / "records" / DEFAULT_RECORD


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("record", nargs="?", default=str(REC))
    ap.add_argument("--seconds", type=float, default=25.0)
    a = ap.parse_args()
    rec = read_at2(a.record)
    ref = make_reference(rec.acc, rec.dt, limits=TableLimits())
    t_end = min(a.seconds, ref.duration)
    m = identified_model("uniaxial")
    print(f"{rec.name}, first {t_end:g} s; time-domain RMS error [g] (NRMS [%]) in the 0-50 Hz band")
    print(f"{'controller':<34} {'with xa noise':>18} {'without':>18}")

    act = ActuatorParams()
    dp = DeltaPCompensation(act.Ps, act.Pr)

    def row(label, make, fn, preview):
        cells = []
        for nx in (2e-6, 0.0):
            c = make()
            o = simulate_uniaxial(lambda ra, rv, rd, x, pL: fn(c, rv, rd, x, pL), ref, t_end, preview=preview,
                                  noise_xa=nx, with_pressure=True)
            r = tracking_metrics(o["a_ref"], o["at_m"], 2000.0)
            cells.append(f"{r['rms_time_g']:.5f} ({r['nrms_pct']:.2f})")
        print(f"{label:<34} {cells[0]:>18} {cells[1]:>18}")

    d = design_attc(m)

    def attc():
        c = d.controller()
        c.dp_comp = dp
        return c
    row(f"ATTC (kp {d.kp:.0f} V/m)", attc, lambda c, v, x_, xa, pL: c.step(v, x_, xa, pL), d.preview)
    for gm in (6.0, 10.0, 14.0, 20.0, 26.0):
        g = design_dfcs(m.tfs()[0], td=m.td, gm_db=gm)
        row(f"DFCS GM {gm:g} dB (kp {g.kp:.0f}, fc {g.f_c:.1f} Hz)",
            lambda g=g: DFCS(5e-4, g.kp, g.ki, 0.0, 200.0, g.num, g.den, dp_comp=dp),
            lambda c, v, x_, xa, pL: c.step(x_, xa, 0.0, pL), g.preview)


if __name__ == "__main__":
    main()
