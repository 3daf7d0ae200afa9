"""AT2 reader and reference processing."""
import numpy as np
import pytest

from shakefmu.errors import LimitError, RecordError
from shakefmu.signals.at2 import parse_at2, read_at2
from shakefmu.signals.reference import TableLimits, make_reference

HEAD = "PEER NGA STRONG MOTION DATABASE RECORD\nEv, 1/1/2000, St, 0\nACCELERATION TIME SERIES IN UNITS OF G\n"


def test_reads_every_shared_record(records):
    for f in records:
        r = read_at2(f)
        assert r.npts > 1000 and 0.001 <= r.dt <= 0.02
        assert 0.01 < r.pga_g < 2.0


def test_kobe_spacing_and_duzce_crlf(records):
    names = {f.stem: f for f in records}
    kobe = read_at2(names["kobe_1995_RSN1106_KJM000"])
    assert kobe.npts == 7500 and kobe.dt == 0.02
    duz = names["duzce_1999_RSN1602_BOL000"]
    assert b"\r\n" in duz.read_bytes()
    r = read_at2(duz)
    assert r.npts == 5590 and r.dt == 0.01
    assert r.pga_g == pytest.approx(0.7392, abs=1e-4)     # SOURCES.md


@pytest.mark.parametrize("body,msg", [
    ("NPTS=3, DT=.01 SEC\n1 2 3 4\n", "NPTS=3"),
    ("NPTS=3\n1 2 3\n", "no DT"),
    ("DT=.01\n1 2 3\n", "no NPTS"),
    ("NPTS=3, DT=.01\n1 x 3\n", "non-numeric"),
    ("NPTS=3, DT=.01\n", "no data"),
    ("NPTS=2, DT=.01\nnan 1\n", "non-finite"),
    ("NPTS=2, DT=0\n1 1\n", "DT must be > 0"),
])
def test_corrupt_records_are_refused(body, msg):
    with pytest.raises(RecordError, match=msg):
        parse_at2(HEAD + body, "bad")


def test_irregular_spacing_parses():
    r = parse_at2(HEAD + "NPTS =  4 , DT =  .010 SEC ,\r\n  1.0E-02   2.0e-2\r\n\r\n 3E-2 4.0E-02\r\n", "x")
    np.testing.assert_allclose(r.acc_g, [0.01, 0.02, 0.03, 0.04])


def test_reference_triple_is_consistent_and_drift_free(records):
    r = read_at2([f for f in records if "kobe" in f.name][0])
    ref = make_reference(r.acc, r.dt, limits=TableLimits())
    h = 1 / ref.fs
    # central differences of d give v and a (spectral derivatives; O(h^2) agreement)
    v_fd = np.gradient(ref.disp, h)
    a_fd = np.gradient(ref.vel, h)
    assert np.max(np.abs(v_fd - ref.vel)) < 1e-3 * np.max(np.abs(ref.vel))
    assert np.max(np.abs(a_fd - ref.acc)) < 1e-2 * np.max(np.abs(ref.acc))
    # starts and ends at rest, centred
    for x in (ref.disp, ref.vel):
        assert abs(x[0]) < 1e-6 and abs(x[-1]) < 1e-6
    assert np.max(np.abs(ref.disp)) <= TableLimits().stroke + 1e-12
    assert ref.limited_by == "stroke" and 0 < ref.limit_factor < 1


def test_limits_refuse_when_not_auto():
    r = np.sin(2 * np.pi * 0.5 * np.arange(4000) * 0.01) * 20.0
    with pytest.raises(LimitError, match="stroke"):
        make_reference(r, 0.01, limits=TableLimits(), auto_scale=False)


@pytest.mark.parametrize("f_hz,amp,limit", [(4.0, 25.0, "velocity"), (20.0, 50.0, "acceleration")])
def test_velocity_and_force_limits_refuse_or_scale(f_hz, amp, limit):
    """A 4 Hz sine of 1 m/s peak stays inside the stroke but not the 0.6 m/s velocity limit; a 20 Hz
    one of 50 m/s2 exceeds only the force limit (3.8 g of table acceleration)."""
    t = np.arange(8000) * 0.001
    r = amp * np.sin(2 * np.pi * f_hz * t)
    lim = TableLimits()
    with pytest.raises(LimitError, match=limit):
        make_reference(r, 0.001, limits=lim, auto_scale=False)
    ref = make_reference(r, 0.001, limits=lim)
    assert ref.limited_by == limit and 0 < ref.limit_factor < 1
    peak = {"velocity": np.max(np.abs(ref.vel)), "acceleration": np.max(np.abs(ref.acc))}[limit]
    assert peak <= getattr(lim, limit) * (1 + 1e-9) and peak >= 0.98 * getattr(lim, limit)
    assert np.max(np.abs(ref.disp)) < lim.stroke


def test_reference_starts_and_ends_at_rest_in_acceleration_too():
    """The rest pads are rest: the displacement window is C2-smooth, so no acceleration step at t = 0
    (a feed-forward controller would turn one into a valve kick)."""
    from shakefmu.signals.test_signals import band_limited_random
    acc = band_limited_random(8.0, 2000.0, 0.5, 20.0, 0.5, seed=4)
    ref = make_reference(acc, 1 / 2000.0, pre=0.5, post=0.5, name="random", limits=TableLimits())
    peak = np.max(np.abs(ref.acc))
    for k in (0, -1):
        assert abs(ref.acc[k]) < 0.02 * peak
        assert abs(ref.vel[k]) < 1e-3 * np.max(np.abs(ref.vel))


def test_the_shipped_records_pair_by_station():
    """compare-6dof --all plays every shipped station: X the first component, Y its mate."""
    from shakefmu.signals.at2 import shipped_records, station_key
    from shakefmu.studies.sixdof_earthquakes import shipped_pairs
    pairs = shipped_pairs()
    files = {}
    for p in shipped_records():
        files.setdefault(station_key(p), []).append(p)
    assert len(pairs) == len(files) >= 10
    for x, y in pairs:
        assert x == sorted(files[station_key(x)])[0]
        if len(files[station_key(x)]) > 1:  # El Centro 1940 ships one component
            assert y is not None and y != x and station_key(y) == station_key(x)
        else:
            assert y is None
    assert sum(y is not None for _, y in pairs) >= 9
