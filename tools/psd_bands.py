"""Where the frequency-domain Table-1 metric of a comparison comes from: per record and controller, the
metric and, per band, the share of its squared PSD difference and the measured PSD's excess over the
reference's.

    shakefmu compare --payload --jobs 2 --no-frf --out DIR
    python tools/psd_bands.py DIR [RECORD ...]

It reads the series ``compare`` saves (``<record>_<controller>_s<seed>.npz``) and scores them as
``shakefmu.metrics.tracking.table1`` does: at its scoring rate, low-passed to its band, Welch PSDs
of 4 s segments.
"""
import sys
from pathlib import Path

import numpy as np
from scipy import signal

from shakefmu.metrics.tracking import G, SCORE_RATE, band_limit

BANDS = [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 2.8), (2.8, 3.3), (3.3, 5.0), (5.0, 10.0), (10.0, 50.0)]


def bands(path, fs=SCORE_RATE, f_band=50.0):
    """(metric [g^2/Hz], share of the squared PSD difference per band, PSD excess per band [%])."""
    d = np.load(path)
    k = np.round(d["t"] * fs)
    on = np.abs(d["t"] * fs - k) < 1e-6
    r = band_limit(d["a_ref"][on] / G, fs, f_band)
    m = band_limit(d["at_m"][on] / G, fs, f_band)
    f, pr = signal.welch(r, fs=fs, nperseg=int(4 * fs))
    _, pm = signal.welch(m, fs=fs, nperseg=int(4 * fs))
    sq = (pm - pr) ** 2
    share, excess = [], []
    for a, b in BANDS:
        w = (f >= a) & (f < b)
        share.append(sq[w].sum() / sq.sum())
        excess.append(100.0 * (pm[w] - pr[w]).sum() / max(pr[w].sum(), 1e-300))
    return float(np.sqrt(np.mean(sq))), share, excess


def main(argv):
    if not argv:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    folder = Path(argv[0])
    files = sorted(folder.glob("*_s*.npz"))
    if not files:
        print(f"no compare series (*_s<seed>.npz) in {folder}", file=sys.stderr)
        return 2
    want = set(argv[1:])
    head = " ".join(f"{a:g}-{b:g}".rjust(8) for a, b in BANDS)
    print(f"{'record':40s} {'ctrl':5s} {'metric':>9s}  share of the squared PSD difference | PSD excess [%]")
    print(f"{'':56s} {head} | {head}")
    for p in files:
        record, ctrl, _ = p.stem.rsplit("_", 2)
        if want and record not in want:
            continue
        metric, share, excess = bands(p)
        print(f"{record[:40]:40s} {ctrl:5s} {metric:9.3g}  " + " ".join(f"{x:8.2f}" for x in share) + " | "
              + " ".join(f"{x:+8.2f}" for x in excess))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
