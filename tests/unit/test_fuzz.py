"""Fuzzing the readers and the CLI's parameter parsing: only shakefmu's own exceptions may escape."""
import math

from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import ROOT
from shakefmu.cosim.execution import parse_param
from shakefmu.cosim.ssp import read_ssd, read_ssv
from shakefmu.errors import ShakefmuError
from shakefmu.signals.at2 import parse_at2, read_at2

HEAD = "PEER NGA STRONG MOTION DATABASE RECORD\nEv, 1/1/2000, St, 0\nACCELERATION TIME SERIES IN UNITS OF G\n"
SSD = (ROOT / "system_specs" / "uniaxial_attc.ssd").read_text()
SSV = (ROOT / "system_specs" / "uniaxial_attc.ssv").read_text()
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

token = st.one_of(st.sampled_from(["NPTS=", "DT=", "SEC", ",", " ", "\r\n", "\n", "\t", "E-02", "-", "nan", "inf",
                                   "1.5", "0", "1e400", "x", "=", "  3", ".01"]),
                  st.text(max_size=6))


@FUZZ
@given(st.lists(token, max_size=40))
def test_at2_parser_raises_only_record_errors(parts):
    text = HEAD + "".join(parts)
    try:
        r = parse_at2(text, "fuzz")
    except ShakefmuError:
        return
    # what it accepts is a usable record
    assert r.npts >= 1 and r.dt > 0 and math.isfinite(r.dt)
    assert len(r.acc) == r.npts


@FUZZ
@given(st.binary(max_size=400))
def test_at2_file_reader_takes_any_bytes(tmp_path, data):
    p = tmp_path / "f.AT2"
    p.write_bytes(HEAD.encode() + data)
    try:
        read_at2(p)
    except ShakefmuError:
        pass


def _mutate(text, draw):
    n = draw(st.integers(1, 4))
    for _ in range(n):
        i = draw(st.integers(0, len(text)))
        j = min(len(text), i + draw(st.integers(0, 40)))
        text = text[:i] + draw(st.text(alphabet='<>/="ab1 .-:\n', max_size=12)) + text[j:]
    return text


@FUZZ
@given(st.data())
def test_ssd_reader_raises_only_spec_errors(tmp_path, data):
    p = tmp_path / "uniaxial_attc.ssd"
    p.write_text(_mutate(SSD, data.draw))
    (tmp_path / "uniaxial_attc.ssv").write_text(SSV)
    try:
        read_ssd(p)
    except ShakefmuError:
        pass


@FUZZ
@given(st.data())
def test_ssv_reader_raises_only_spec_errors(tmp_path, data):
    p = tmp_path / "x.ssv"
    p.write_text(_mutate(SSV, data.draw))
    try:
        read_ssv(p)
    except ShakefmuError:
        pass


@FUZZ
@given(st.text(max_size=40))
def test_param_parser_raises_only_spec_errors(text):
    try:
        p = parse_param(text)
    except ShakefmuError:
        return
    assert p.component and p.name
    if p.type == "Real":
        assert math.isfinite(p.value)
