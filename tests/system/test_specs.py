"""System specs: shipped files current and valid, bad specs refused with a reason."""
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT
from shakefmu.cosim.master import Master
from shakefmu.cosim.ssp import Parameter, read_ssd, read_ssv
from shakefmu.errors import ConnectionCheckError, SpecError
from shakefmu.catalogue import SYSTEMS, write_specs


def test_shipped_specs_are_generated_from_the_package(tmp_path):
    write_specs(tmp_path)
    for name in SYSTEMS:
        new, old = read_ssd(tmp_path / f"{name}.ssd"), read_ssd(ROOT / "system_specs" / f"{name}.ssd")
        assert [c.name for c in new.components] == [c.name for c in old.components]
        assert [str(c) for c in new.connections] == [str(c) for c in old.connections]
        assert (new.step, new.algorithm, new.order) == (old.step, old.algorithm, old.order)
        pn = {(p.component, p.name): p.value for p in read_ssv(tmp_path / f"{name}.ssv")}
        po = {(p.component, p.name): p.value for p in read_ssv(ROOT / "system_specs" / f"{name}.ssv")}
        assert pn.keys() == po.keys(), "run 'shakefmu specs' to regenerate system_specs/"
        # the designs (a bisection over Riccati solutions) and the static preloads (a linear solve)
        # move in their last digits with the LAPACK build: 2e-8 of ATTC's q_kf, 1e-11 Pa of a zero
        # preload. An installed package therefore runs the checkout's files, not regenerated ones.
        for k in pn:
            assert pn[k] == (pytest.approx(po[k], rel=1e-6, abs=1e-6) if isinstance(po[k], float) else po[k]), k


def test_defaults_are_design_md_section5():
    ps = {(p.component, p.name): p.value for p in read_ssv(ROOT / "system_specs" / "uniaxial_dfcs.ssv")}
    assert ps[("actuator", "Ps")] == 20.7e6 and ps[("actuator", "Pr")] == 0.35e6
    assert ps[("actuator", "A")] == 1.31e-3 and ps[("actuator", "beta")] == 0.7e9
    assert ps[("actuator", "tau")] == 0.01 and ps[("actuator", "Cl")] == 2e-12
    assert ps[("platform", "mt")] == 260.0 and ps[("platform", "ct")] == 500.0
    assert ps[("actuator", "Q_rated")] == pytest.approx(38 / 60000)


def _copy_spec(tmp_path, fmu_dir, edit):
    ssd = (ROOT / "system_specs" / "uniaxial_dfcs.ssd").read_text().replace("../fmus/", f"{fmu_dir}/")
    ssd = edit(ssd)
    shutil.copy(ROOT / "system_specs" / "uniaxial_dfcs.ssv", tmp_path / "uniaxial_dfcs.ssv")
    p = tmp_path / "uniaxial_dfcs.ssd"
    p.write_text(ssd)
    return p


def test_malformed_and_invalid_xml(tmp_path):
    bad = tmp_path / "bad.ssd"
    bad.write_text("<ssd:SystemStructureDescription")
    with pytest.raises(SpecError, match="malformed XML"):
        read_ssd(bad)
    bad.write_text('<?xml version="1.0"?><ssd:SystemStructureDescription '
                   'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="x"/>')
    with pytest.raises(SpecError, match="not a valid SSP 1.0 file"):
        read_ssd(bad)


@pytest.mark.parametrize("old,new,exc,msg", [
    ('endElement="ctrl" endConnector="x_ref"', 'endElement="ctrl" endConnector="nope"', SpecError, "no variable 'nope'"),
    ('startConnector="d_pre"', 'startConnector="v_pre"', ConnectionCheckError, "unit mismatch"),
    ('startElement="ctrl" startConnector="u"', 'startElement="actuator" startConnector="u"', ConnectionCheckError,
     "must be an output"),
    ('order="ctrl platform actuator ground"', 'order="ctrl platform actuator"', SpecError, "order must list"),
    ('step="0.00025"', 'step="-1"', SpecError, "step must be > 0"),
    ('name="ctrl" source', 'name="ground" source', SpecError, "duplicate component"),
])
def test_bad_connections_name_the_reason(tmp_path, fmu_dir, old, new, exc, msg):
    p = _copy_spec(tmp_path, fmu_dir, lambda s: s.replace(old, new, 1))
    with pytest.raises(exc, match=msg):
        Master(read_ssd(p)).run(0.01)


def test_missing_fmu_and_unknown_parameter(tmp_path, fmu_dir):
    p = _copy_spec(tmp_path, tmp_path / "nowhere", lambda s: s)
    with pytest.raises(SpecError, match="FMU not found"):
        Master(read_ssd(p)).run(0.01)
    p = _copy_spec(tmp_path, fmu_dir, lambda s: s)
    with pytest.raises(SpecError, match="no variable 'bogus'"):
        Master(read_ssd(p), overrides=[Parameter("actuator", "bogus", 1.0)]).run(0.01)
    with pytest.raises(SpecError, match="decimation 2 of"):
        Master(read_ssd(p)).run(0.00075)


def test_cli_validate_counts_problems(tmp_path, fmu_dir):
    bad = tmp_path / "bad.ssd"
    bad.write_text("<oops")
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "validate", str(fmu_dir / "DFCS.fmu"),
                        str(ROOT / "system_specs" / "uniaxial_dfcs.ssd"), str(bad)], capture_output=True, text=True)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "malformed XML" in r.stdout and "Traceback" not in r.stderr


def test_cli_user_errors_exit_nonzero_without_traceback(tmp_path):
    spec = str(ROOT / "system_specs" / "uniaxial_dfcs.ssd")
    corrupt = tmp_path / "corrupt.AT2"
    corrupt.write_text("PEER\nx\nACC\nNPTS=5, DT=.01\n1 2 3\n")
    for args, msg in ((["run", spec, "--record", str(corrupt)], "NPTS=5"),
                      (["run", spec, "--param", "actuator.beta=-1", "--stop-time", "0.01"], "beta"),
                      (["run", spec, "--param", "nonsense"], "component.name=value"),
                      (["run", str(tmp_path / "none.ssd")], "cannot read")):
        r = subprocess.run([sys.executable, "-m", "shakefmu.cli"] + args + ["-q"], capture_output=True,
                           text=True, cwd=tmp_path)
        assert r.returncode != 0, args
        assert msg in r.stderr, r.stderr
        assert "Traceback" not in r.stderr, r.stderr


def test_fmu_readmes_are_current():
    from shakefmu.fmi.docs import fmu_readme
    from shakefmu.fmus import ADAPTERS
    for name in ADAPTERS:
        assert (ROOT / "fmus" / name / "README.md").read_text() == fmu_readme(name), \
            "run 'shakefmu specs' to regenerate fmus/*/README.md"


@pytest.mark.parametrize("name", ["uniaxial_attc_payload", "sixdof_adc"])
def test_parameter_sets_read_back_are_the_ones_written(name, specs):
    """catalogue.params_of is the inverse of how the catalogue writes a model's parameters: the
    plant read from a shipped spec is the model default it was written from, an override wins."""
    from dataclasses import asdict
    from shakefmu import catalogue
    from shakefmu.cosim.ssp import as_parameters, read_ssd
    from shakefmu.models.hydraulics import ActuatorParams
    from shakefmu.models.sixdof import SixDofParams, actuator_params
    from shakefmu.models.uniaxial import UniaxialParams
    system = read_ssd(specs / f"{name}.ssd")
    if name.startswith("uniaxial"):
        pairs = [(catalogue.ACTUATOR, ActuatorParams, ActuatorParams()), (catalogue.PLATFORM, UniaxialParams, UniaxialParams())]
    else:
        pairs = [(catalogue.PLATFORM, SixDofParams, SixDofParams())]
        pairs += [(a, ActuatorParams, None) for a in catalogue.ACTUATORS]
    for comp, cls, want in pairs:
        got = catalogue.params_of(system, comp, cls)
        if want is not None:
            assert asdict(got) == asdict(want), comp
        assert type(got.valve_order if cls is ActuatorParams else got.stroke) in (int, float)
    if name.startswith("sixdof"):
        base = actuator_params()
        a1 = catalogue.params_of(system, "act1", ActuatorParams)
        assert (a1.A, a1.valve_order, a1.linear) == (base.A, base.valve_order, base.linear)
        assert catalogue.params_of(system, catalogue.PLATFORM, SixDofParams).ux == list(SixDofParams().ux)
    ov = as_parameters({f"{catalogue.PLATFORM}.stroke": 0.5, f"{catalogue.CTRL}.stroke": 9.0})
    assert catalogue.params_of(system, catalogue.PLATFORM, cls if name.startswith("uniaxial") else SixDofParams,
                               ov).stroke == 0.5
