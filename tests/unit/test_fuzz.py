"""Fuzzing the readers and the CLI's parameter parsing: only shakefmu's own exceptions may escape."""
import math

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import ROOT
from shakefmu.cosim.ssp import parameter_from_text as parse_param, read_ssd, read_ssv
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


def test_overrides_in_every_form_become_the_same_parameters():
    import numpy as np
    from shakefmu.cosim.ssp import as_parameters
    from shakefmu.errors import SpecError
    text = as_parameters(["platform.mt=300", "platform.ct=12.5", "ctrl.dp_comp=true", "ground.record=kobe"])
    typed = as_parameters({"platform.mt": 300, "platform.ct": np.float64(12.5), "ctrl.dp_comp": True,
                           "ground.record": "kobe"})
    assert [(p.component, p.name, p.value, p.type) for p in text] == \
           [(p.component, p.name, p.value, p.type) for p in typed] == \
           [("platform", "mt", 300, "Integer"), ("platform", "ct", 12.5, "Real"), ("ctrl", "dp_comp", True, "Boolean"),
            ("ground", "record", "kobe", "String")]
    assert type(typed[1].value) is float and text[0].origin == "--param" and typed[0].origin == "params"
    for bad, words in (({"mt": 1.0}, "params: 'mt'"), ({"platform.mt": [1.0]}, "a bool, int, float or str"),
                       ({"platform.mt": float("nan")}, "finite"), (["platform.mt"], "expected component.name=value"),
                       (["platform.mt=inf"], "finite")):
        with pytest.raises(SpecError, match=words):
            as_parameters(bad)
