"""Drive files and the drive iteration's arithmetic: a file is read back exactly and refused by name
when malformed; one correction through the true FRF reproduces the target; the noise weight leaves
alone what does not repeat."""
import numpy as np
import pytest

from shakefmu.errors import ConfigurationError
from shakefmu.metrics.tracking import band_limit
from shakefmu.signals.drive import SIXDOF, UNIAXIAL, Drive, read_drive, write_drive
from shakefmu.signals.reference import derivatives, make_reference
from shakefmu.studies.iterate import correction, noise_weight, run_frf

FS = 2000.0


def _reference(seed=4, seconds=6.0):
    rng = np.random.default_rng(seed)
    return make_reference(rng.standard_normal(int(seconds * 200)), 1 / 200.0, fs=FS, f_lp=40.0, limits=None)


def _drive(k=1, meta=None):
    refs = [_reference(seed=j + 1) for j in range(k)]
    a, v, d = (np.column_stack([getattr(r, q) for r in refs]) for q in ("acc", "vel", "disp"))
    return Drive(FS, a, v, d, 0.5 * a, UNIAXIAL if k == 1 else SIXDOF, meta or {"iteration": 2})


@pytest.mark.parametrize("k", [1, 6], ids=["uniaxial", "6-DOF"])
def test_a_drive_file_reads_back_exactly(tmp_path, k):
    d = _drive(k, {"record": "x", "iteration": 3})
    back = read_drive(write_drive(tmp_path / "d.csv", d))
    assert back.dofs == d.dofs and back.fs == FS and back.meta == {"record": "x", "iteration": 3}
    for q in ("acc", "vel", "disp", "target"):
        assert np.array_equal(getattr(back, q), getattr(d, q)), q
    assert not (tmp_path / "d.csv.tmp").exists()
    refs = back.references()
    assert len(refs) == k and np.array_equal(refs[0].acc, d.acc[:, 0])


def _csv(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(f"{x:g}" for x in r) for r in rows) + "\n")
    return path


@pytest.mark.parametrize("header, times, words", [
    ("time,a_ref,v_ref,d_ref", np.arange(10) / FS, ["missing column", "a_target"]),
    ("time,a_ref,v_ref,d_ref,a_target", np.r_[0, 1, 2, 4, 5, 6, 7, 8, 9, 10] / FS, ["uniform grid"]),
    ("time,a_ref,v_ref,d_ref,a_target", 0.1 + np.arange(10) / FS, ["uniform grid from 0"]),
], ids=["a column missing", "a gap in time", "not from 0"])
def test_a_malformed_drive_is_refused_by_name(tmp_path, header, times, words):
    n = len(header.split(","))
    p = _csv(tmp_path / "bad.csv", header, [[t] + [0.0] * (n - 1) for t in times])
    with pytest.raises(ConfigurationError) as e:
        read_drive(p, UNIAXIAL)
    assert all(w in str(e.value) for w in words) and "bad.csv" in str(e.value)


def test_a_missing_or_wrong_kind_of_drive_is_refused(tmp_path):
    with pytest.raises(ConfigurationError, match="drive file not found"):
        read_drive(tmp_path / "nowhere.csv")
    p = write_drive(tmp_path / "uni.csv", _drive(1))
    with pytest.raises(ConfigurationError, match="6-DOF drive has"):
        read_drive(p, SIXDOF)


def _respond(x, H_of_f):
    """A linear table: y = H x, through the spectrum (columns independent)."""
    f = np.fft.rfftfreq(x.shape[0], 1 / FS)
    return np.fft.irfft(H_of_f(f)[:, None] * np.fft.rfft(x, axis=0), x.shape[0], axis=0)


def test_one_correction_through_the_true_frf_reproduces_the_target():
    # a table 2 ms late with 10 % too much gain above 10 Hz, rolling off at 60 Hz
    def H(f):
        s = 2j * np.pi * f
        return np.exp(-s * 2e-3) * (1 + 0.1 * (s / (2 * np.pi * 10)) / (1 + s / (2 * np.pi * 10))) / (1 + s / (2 * np.pi * 60))
    ref = _reference()
    target = ref.acc[:, None]
    y0 = _respond(target, H)
    f = np.fft.rfftfreq(target.shape[0], 1 / FS)
    m = int(np.searchsorted(f, 100.0))
    da, dv, dd = correction(target - y0, FS, H(f[1:m + 1])[:, None, None], 0.1, 50.0, 1.0, 1.0, 2.0)
    y1 = _respond(target + da, H)
    e0, e1 = (np.sqrt(np.mean(band_limit((target - y)[:, 0], FS) ** 2)) for y in (y0, y1))  # the scored band
    assert e0 > 0.05 * np.sqrt(np.mean(target ** 2))  # the table really misses it
    assert e1 < 0.01 * e0, (e0, e1)
    # the correction is a drift-free triple: at rest at both ends, acceleration and velocity its derivatives
    a, v = derivatives(dd[:, 0], FS)
    assert np.allclose(a, da[:, 0], atol=1e-9 * np.max(np.abs(da))) and np.allclose(v, dv[:, 0], atol=1e-12)
    assert abs(dd[0, 0]) < 1e-9 * np.max(np.abs(dd)) and abs(dd[-1, 0]) < 1e-9 * np.max(np.abs(dd))
    # half the gain corrects half the error (a linear table)
    da2, _, _ = correction(target - y0, FS, H(f[1:m + 1])[:, None, None], 0.1, 50.0, 0.5, 1.0, 2.0)
    assert np.allclose(da2, 0.5 * da)


def test_the_noise_weight_keeps_what_repeats_and_drops_what_does_not():
    rng = np.random.default_rng(1)
    n = int(20 * FS)
    random = rng.standard_normal((n, 1)) * 0.01
    f = np.linspace(0.5, 50, 100)
    assert np.all(noise_weight(random * 1.0, np.zeros_like(random), FS, f) == 1.0)  # nothing random: all of it
    w_noise = noise_weight(random * 1.0, random, FS, f)
    assert np.all(w_noise == 0.0)  # all of it random: none of it
    t = np.arange(n) / FS
    tone = 0.1 * np.sin(2 * np.pi * 5 * t)[:, None]
    w = noise_weight(tone + random, random, FS, f)[:, 0]
    assert w[np.argmin(abs(f - 5))] > 0.99 and np.median(w) < 0.2


def test_the_frf_of_a_run_is_its_h1_where_coherent_and_the_model_elsewhere():
    rng = np.random.default_rng(3)
    x = _reference(seed=5, seconds=30.0).acc  # 0-40 Hz
    def H(f):
        return 1.0 / (1 + 2j * np.pi * f / (2 * np.pi * 20))
    y = _respond(x[:, None], H)[:, 0] + 0.01 * rng.standard_normal(x.size)
    f = np.array([2.0, 10.0, 30.0, 300.0])
    model = np.full((f.size, 1, 1), 7.0 + 0j)
    h = run_frf(x, y, FS, f, model)[:, 0, 0]
    assert np.allclose(h[:3], H(f[:3]), rtol=0.03), h
    assert h[3] == 7.0  # nothing played at 300 Hz: the model's
