"""Reproduce the coupling numbers of the README / closing note.

Usage: python tools/coupling_report.py [FMU_DIR]

Prints the exact eigen-analysis of the actuator-platform joint (monolithic, Jacobi, Gauss-Seidel)
and, with built FMUs, the co-simulated FRF error against Nakata eqs. (12)-(13) at the shipped step.
"""
import sys
from pathlib import Path

import control
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import plant_pair  # noqa: E402

from shakefmu.cosim.master import Master  # noqa: E402
from shakefmu.cosim.observers import MemoryRecorder  # noqa: E402
from shakefmu.design.analytic import linear_ss, nakata_tfs, oil_column_mode  # noqa: E402
from shakefmu.design.coupling import coupled_oil_column  # noqa: E402
from shakefmu.fmi.build import ensure_built  # noqa: E402
from shakefmu.models.hydraulics import ActuatorParams  # noqa: E402
from shakefmu.models.uniaxial import UniaxialParams  # noqa: E402
from shakefmu.signals.test_signals import multisine  # noqa: E402


def main():
    a, p = ActuatorParams(linear=True), UniaxialParams()
    f, z = oil_column_mode(linear_ss(a, p))
    print(f"monolithic oil column: {f:.2f} Hz, damping {z:.4f}")
    for h in (5e-4, 2.5e-4, 1e-4):
        _, zj = coupled_oil_column(a, p, h, "jacobi")
        _, zg = coupled_oil_column(a, p, h, "gauss-seidel")
        print(f"step {h * 1e3:.2f} ms: Jacobi {zj:+.4f}  Gauss-Seidel {zg:+.4f}")
    fmu_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("fmus")
    for name in ("HydraulicActuator", "UniaxialPlatform"):
        ensure_built(fmu_dir / f"{name}.fmu")
    for h in (5e-4, 2.5e-4):
        period = 4.0
        r, freqs = multisine(period, 1 / h, np.arange(0.5, 50.01, 0.25), amplitude=0.05, seed=3)
        s = plant_pair(fmu_dir, h, ct=0.0, stop=3 * period)
        rec = MemoryRecorder(["actuator.u", "platform.xa", "platform.at"])
        Master(s, observers=[rec], manipulators=[
            lambda n, t, m: m.set_input("actuator", "u", r[n % r.size] - 20.0 * m.value("platform", "xa"))]).run()
        k = np.round(freqs * period).astype(int)
        U, X, A = (np.fft.rfft(rec[c][-r.size:])[k] for c in ("actuator.u", "platform.xa", "platform.at"))
        tfs = nakata_tfs(ActuatorParams(linear=True), UniaxialParams(ct=0.0))
        zz = np.exp(1j * 2 * np.pi * freqs * h)
        for meas, key in ((X / U, "xa_u"), (A / U, "at_u")):
            ref = np.array([control.evalfr(control.sample_system(tfs[key], h, "zoh"), q) for q in zz]) * zz
            e = meas / ref
            print(f"step {h * 1e3:.2f} ms {key}: max |dB| {np.max(np.abs(20 * np.log10(np.abs(e)))):.3f}, "
                  f"max |deg| {np.max(np.abs(np.degrees(np.angle(e)))):.2f} (0.5-50 Hz)")


if __name__ == "__main__":
    main()
