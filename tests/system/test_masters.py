"""One SSP archive, several masters: shakefmu's (through FMI and in-process) and libcosimpy must
compute the same run; the bench's report has the promised shape."""
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from lxml import etree

from conftest import ROOT
from helpers import spec_copy
from shakefmu.cosim.fmu import FMUInstance
from shakefmu.cosim.master import Master, feedthrough
from shakefmu.cosim.observers import MemoryRecorder
from shakefmu.cosim.ssp import NS, Parameter, _schema, _to_jacobi, pack_ssp, read_ssd, read_ssv, write_ssv

pytestmark = [pytest.mark.interop, pytest.mark.slow]

STEP = 1e-4
#: fmpy.ssp counts time by adding up the step: a step exact in binary (122 us, still a stable Jacobi
#: step for the plant joint) keeps its times those of shakefmu's master, t0 + n h, to the last bit
FMPY_STEP = 2.0 ** -13
#: agreement of two masters running the same system, relative to each connector's peak: the
#: round-off of their time keeping, amplified most in the 6-DOF valve commands by the delta-p
#: pressure lead's high-frequency gain (1.2e-9 measured; other connectors 3e-10 or less)
AGREE = 5e-9
RUN = 0.5  # 5000 steps of the 40 Hz plant joint (oil column damped in about 0.3 s)


def run(spec, stop, in_process=False, common=None, **kw):
    s = read_ssd(spec)
    if common:
        s.algorithm, s.step = "jacobi", common
        for c in s.components:
            c.decimation = 1
    m = MemoryRecorder()
    info = Master(s, observers=[m], in_process=in_process, **kw).run(stop)
    assert info.complete, info.reason
    return m


@pytest.fixture(scope="module")
def uniaxial(tmp_path_factory, fmu_dir):
    return spec_copy(tmp_path_factory.mktemp("uni"), fmu_dir, "uniaxial_attc")


#: every shipped system, and its run length for the cross-master checks: the masters agree to round-off
#: from the first step on, and the tables are moving (moved) after 0.25 s; 1.5 s is 15 000 steps of
#: each master's time keeping at 0.1 ms (the 6-DOF systems have 11 FMUs at 10 kHz)
SYSTEMS = [("uniaxial_attc", 2.0), ("uniaxial_attc_payload", 1.5), ("uniaxial_dfcs", 1.5),
           ("uniaxial_dfcs_payload", 1.5), ("uniaxial_identify", 1.5), ("uniaxial_identify_payload", 1.5),
           ("sixdof_adc", 0.8), ("sixdof_tvc", 0.8)]


def moved(rec):
    """(Checked on the systems that play a record; the identification systems' first seconds are a
    small valve excitation under a weak loop.) The run went somewhere: the actuators travelled ten times the displacement noise (2 um), or
    the table accelerated at ten times the accelerometer noise (0.01 m/s2)."""
    xa = [c for c in rec.columns if c.split(".")[1] == "xa" or c.split(".")[1].startswith("xa[")]
    at = [c for c in rec.columns if c.split(".")[1] in ("at", "a_x", "a_y", "a_z")]
    return (max(float(np.max(np.abs(rec[c]))) for c in xa) > 2e-5
            or max([float(np.max(np.abs(rec[c]))) for c in at] or [0.0]) > 0.1)


def test_every_shipped_system_is_checked():
    shipped = sorted(p.stem for p in (ROOT / "system_specs").glob("*.ssd"))
    assert sorted(n for n, _ in SYSTEMS) == shipped


def fed_through(spec):
    """Outputs that depend directly on an input, as component.variable."""
    out = set()
    for c in read_ssd(spec).components:
        out |= {f"{c.name}.{o}" for o, d in feedthrough(FMUInstance(c.name, c.path)).items() if d}
    return out


@pytest.mark.parametrize("name,stop", [("uniaxial_attc", 0.5), ("uniaxial_dfcs", 0.5), ("sixdof_adc", 0.25),
                                       ("sixdof_tvc", 0.25)])
def test_in_process_run_is_the_fmi_run_bit_for_bit(tmp_path, fmu_dir, name, stop, monkeypatch):
    """The no-FMI floor of the bench, and the FRF runs, run the same adapter code: every recorded value
    identical; and so are the runs with the compiled steps taken by Python (SHAKEFMU_FMI_COMPILED=0,
    in-process and through FMI) and the FMI run with the binary forwarding every call to pythonfmu's
    wrapper instead of stepping in one call (SHAKEFMU_FMI_FAST=0, launcher.c)."""
    spec = spec_copy(tmp_path, fmu_dir, name)
    a, b = run(spec, stop), run(spec, stop, in_process=True)
    monkeypatch.setenv("SHAKEFMU_FMI_COMPILED", "0")
    d, e = run(spec, stop), run(spec, stop, in_process=True)
    monkeypatch.setenv("SHAKEFMU_FMI_FAST", "0")
    c = run(spec, stop)
    assert a.columns == b.columns == c.columns and a.data.shape == b.data.shape and a.data.shape[0] > 10
    for other in (b, c, d, e):
        assert np.array_equal(a.data, other.data)
    assert np.max(np.abs(a.data)) > 0  # something moved


def test_archive_is_valid_ssp_and_a_jacobi_system(uniaxial, tmp_path):
    """What an archive holds: the system as a Jacobi system at a fifth of its step, the plant-joint
    FMUs extrapolating their inputs, the controllers sampling at their own period and the platform's
    noise on its own period's grid, as component-level bindings (all libcosim reads)."""
    from shakefmu.cosim.ssp import JACOBI_REFINE
    ssp = pack_ssp(uniaxial, tmp_path)
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        z.extractall(tmp_path / "x")
    assert {"SystemStructure.ssd", "resources/ATTC.fmu", "resources/uniaxial_attc.ctrl.ssv"} <= names
    root = etree.parse(str(tmp_path / "x" / "SystemStructure.ssd"))
    assert _schema("SystemStructureDescription.xsd").validate(root)
    # libcosim reads component-level bindings only: none is left at system level
    assert root.find("ssd:System/ssd:ParameterBindings", NS) is None
    assert len(root.findall("ssd:System/ssd:Elements/ssd:Component/ssd:ParameterBindings", NS)) == 4
    spec, arch = read_ssd(uniaxial), read_ssd(tmp_path / "x" / "SystemStructure.ssd")
    assert arch.algorithm == "jacobi" and arch.step == pytest.approx(spec.step / JACOBI_REFINE)
    rate = {c.name: c.decimation * arch.step for c in arch.components}
    assert rate["platform"] == rate["actuator"] == rate["ctrl"] == arch.step
    assert rate["ground"] == pytest.approx(2 * spec.step)  # a table look-up keeps its own rate
    got = {(p.component, p.name): p.value for p in arch.parameters}
    assert got[("platform", "extrapolate_inputs")] is True and got[("actuator", "extrapolate_inputs")] is True
    assert got[("ctrl", "Ts")] == pytest.approx(2 * spec.step)
    assert got[("platform", "noise_dt")] == pytest.approx(spec.step)
    hints = [float(e.get("value")) for e in root.iter("{http://opensimulationplatform.com/SSP/OSPAnnotations}"
                                                        "StepSizeHint")]
    assert sorted(hints) == sorted(rate.values())


def _plant_and_command(col):
    """The signals the archive must reproduce: table/platform and actuator accelerations, actuator
    forces, valve commands."""
    c, v = col.split(".")
    return c not in ("ground", "ref") and (v in ("at", "Fa", "u") or v.startswith(("a_", "u[", "aa[")))


#: the archive against the shipped Gauss-Seidel system at the shipped step, worst plant or command
#: signal relative to its peak (docs/interop.md). 2 % except where the shipped system is itself
#: converged no closer: there the table is still near sensor-noise level and the loop feeds the
#: noise back, and the same Gauss-Seidel system at the archive's step differs from the shipped one
#: by 4.3 % (DFCS), 4.0 % (DFCS, payload) and 1.9 % (TVC); measured 5.5 %, 5.1 % and 2.1 %. Against
#: Gauss-Seidel at the archive's step every archive is within 2 % (checked first).
ARCHIVE_VS_SPEC = {"uniaxial_dfcs": 0.06, "uniaxial_dfcs_payload": 0.06, "sixdof_tvc": 0.04}
#: how long each archive runs [s]: 3 s of the uniaxial systems' records; on the 6-DOF table 2 s of
#: band-limited random motion in all six DOFs at once (ARCHIVE_SIGNAL), which moves it from the
#: start: the first 5 s of Kobe move it at sensor-noise level only (a_z peaks at 0.03 m/s2, where the
#: 0.0014 m/s2 the schemes differ by is 5 %), and 10 s of it cost 11 FMUs 200 000 steps at the
#: archive's 0.05 ms under each of four runs (3 s, half as long again, gave worst errors within 0.2 % of
#: peak of these)
ARCHIVE_RUNS = {"sixdof_adc": 2.0, "sixdof_tvc": 2.0}
#: the 6-DOF archives' input: SixDofMotion's random test signal, all DOFs, 1-30 Hz, 1 m/s2 and 1 rad/s2
ARCHIVE_SIGNAL = [Parameter("ref", "signal", 1, "Integer"), Parameter("ref", "dof", 0, "Integer"),
                  Parameter("ref", "f0", 1.0), Parameter("ref", "f1", 30.0), Parameter("ref", "length", 4.0)]


def with_parameters(spec, extra):
    """``spec``'s .ssv rewritten with ``extra`` parameters (replacing any of the same name)."""
    ssv = spec.with_suffix(".ssv")
    names = {(p.component, p.name) for p in extra}
    kept = [p for p in read_ssv(ssv) if (p.component, p.name) not in names]
    write_ssv(ssv, spec.stem, kept + list(extra))
    return spec


@pytest.mark.parametrize("name", [n for n, _ in SYSTEMS])
def test_archive_as_built_gives_the_systems_physics_in_libcosim(fmu_dir, tmp_path, name):
    """libcosim on the archive exactly as pack_ssp writes it (its own step hints), 3 s of the
    system's shipped input (6-DOF: 2 s of random motion in all six DOFs): every real finite; the same as shakefmu's master on that archive
    (AGREE); and the plant and command signals those of the shipped Gauss-Seidel system. shakefmu's
    runs here are in-process, bit-identical to its FMI runs (test_in_process_run_is_the_fmi_run_bit_for_bit)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is a test dependency: pip install -e '.[test]'")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    spec = spec_copy(tmp_path, fmu_dir, name)
    if name.startswith("sixdof"):
        with_parameters(spec, ARCHIVE_SIGNAL)
    stop = ARCHIVE_RUNS.get(name, 3.0)  # [s]
    zipfile.ZipFile(pack_ssp(spec, tmp_path)).extractall(tmp_path / "x")
    arch = read_ssd(tmp_path / "x" / "SystemStructure.ssd")
    h = arch.step
    n = int(round(stop / h))
    ex = CosimExecution.from_ssp_file(str(tmp_path / "x"), step_size=int(round(h * 1e9)))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    refs = {}
    for sl in ex.slave_infos():
        for v in ex.slave_variables(sl.index):
            if v.causality == 2 and v.type == 0:
                refs[f"{sl.name.decode()}.{v.name.decode()}"] = (sl.index, v.reference)
                obs.start_time_series(sl.index, v.reference, CosimVariableType.REAL)
    assert ex.simulate_until(int(round(stop * 1e9)))
    ours = MemoryRecorder()
    assert Master(arch, observers=[ours], refresh_feedthrough=False, in_process=True).run(stop).complete
    for col, (idx, vr) in refs.items():
        t_ns, _, vals = obs.time_series_real_samples(idx, vr, from_step=1, sample_count=n)
        vals = np.asarray(vals)
        assert vals.size and np.all(np.isfinite(vals)), col
        k = np.round(np.asarray(t_ns) * 1e-9 / h).astype(int)
        peak = max(np.max(np.abs(ours[col])), 1e-300)
        assert np.max(np.abs(vals - ours[col][k])) <= AGREE * peak, col
    # the archive's physics is Gauss-Seidel's at the archive's step: the same system, Gauss-Seidel
    # in its own order, at that step, its controllers at their period and its noise on its grid
    fine = read_ssd(spec)
    binds = _to_jacobi(fine, etree.Element("none"))
    fine.algorithm = "gauss-seidel"
    fine.parameters += [b for b in binds if b.name != "extrapolate_inputs"]
    gs_fine = MemoryRecorder()
    assert Master(fine, observers=[gs_fine], in_process=True).run(stop).complete
    cols = [c for c in gs_fine.columns if _plant_and_command(c)]
    assert len(cols) >= 3
    every = int(round(read_ssd(spec).step / h))  # compared at the system's communication points
    err = {c: np.max(np.abs(ours[c][::every] - gs_fine[c][::every])) / np.max(np.abs(gs_fine[c])) for c in cols}
    worst = max(err, key=err.get)
    assert err[worst] <= 0.02, (worst, err[worst])
    # and the shipped system at its own step
    gs = run(spec, stop, in_process=True)
    assert "identify" in name or moved(gs), "the run is too short to matter"
    err = {c: np.max(np.abs(ours[c][::every] - gs[c])) / np.max(np.abs(gs[c])) for c in cols}
    worst = max(err, key=err.get)
    assert err[worst] <= ARCHIVE_VS_SPEC.get(name, 0.02), (worst, err[worst])


@pytest.mark.parametrize("name,length", SYSTEMS, ids=[n for n, _ in SYSTEMS])
def test_libcosim_computes_the_same_run(fmu_dir, tmp_path, name, length):
    """libcosimpy on the packed archive and shakefmu's master in Jacobi mode at the same 0.1 ms step:
    AGREE of each connector's peak on every output. Outputs fed through from an input (the table
    accelerations) are passed on by libcosim as computed during the step, from the old inputs;
    shakefmu's master re-reads them once the inputs are new unless refresh_feedthrough is off, as
    here. With the refresh on, a system that feeds them to another component differs (checked)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is a test dependency: pip install -e '.[test]'")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    spec = spec_copy(tmp_path, fmu_dir, name)
    ssp = pack_ssp(spec, tmp_path, common_step=STEP)
    zipfile.ZipFile(ssp).extractall(tmp_path / "x")
    ours = run(spec, length, common=STEP, refresh_feedthrough=False)
    assert "identify" in name or moved(ours), "the run is too short to matter"
    n = int(round(length / STEP))
    ex = CosimExecution.from_ssp_file(str(tmp_path / "x"), step_size=int(round(STEP * 1e9)))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    slaves = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {}
    for name, idx in slaves.items():
        for v in ex.slave_variables(idx):
            if v.causality == 2 and v.type == 0:  # Real outputs
                refs[f"{name}.{v.name.decode()}"] = (idx, v.reference)
                obs.start_time_series(idx, v.reference, CosimVariableType.REAL)
    assert ex.simulate_until(int(round(length * 1e9)))
    fed = fed_through(spec)
    assert fed and all(f.startswith("platform.a") for f in fed), fed
    compared = 0
    for col, (idx, vr) in refs.items():
        t_ns, steps, vals = obs.time_series_real_samples(idx, vr, from_step=1, sample_count=n)
        assert len(vals) == n, col
        mine = ours[col][1:]  # row k of ours is t = k h; libcosim's step k sample is t = k h too
        assert np.allclose(np.asarray(t_ns) * 1e-9, ours.time[1:], atol=1e-12)
        peak = max(np.max(np.abs(mine)), 1e-300)
        err = np.max(np.abs(np.asarray(vals) - mine)) / peak
        assert err <= AGREE, (col, err)
        compared += 1
    assert compared >= 20 and compared == len(refs)
    consumed = {f"{c.start[0]}.{c.start[1]}" for c in read_ssd(spec).connections} & fed
    if consumed:  # another component takes a fed-through output: the refresh changes the run
        refreshed = run(spec, length, common=STEP)
        col = sorted(consumed)[0]
        assert np.max(np.abs(refreshed[col] - ours[col])) > 0, col


def test_bench_report_has_every_figure(tmp_path):
    """A short bench: the JSON the issue asks for, with consistent ratios (timings are not tested)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is a test dependency: pip install -e '.[test]'")
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "bench", "--duration", "0.05", "--common-duration",
                        "0.02", "--sixdof-duration", "0.005", "--repeat", "2", "--json", str(out), "-q"],
                       capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    rep = json.loads(out.read_text())
    u = rep["uniaxial"]
    for k in ("rtf", "a_s", "b_s", "c_s", "d_s", "a_over_b", "a_over_c", "a_over_d"):
        assert u[k] > 0, k
    assert u["a_over_b"] == pytest.approx(u["a_s"] / u["b_s"])
    assert u["a_over_d"] == pytest.approx(u["a_s"] / u["d_s"])
    assert rep["sixdof"]["rtf"] > 0 and rep["sixdof"]["a_over_d"] > 0
    assert rep["instantiate_ms_max"] == max(rep["instantiate_ms"].values()) > 0
    assert set(rep["instantiate_ms"]) >= {"ATTC", "GroundMotion", "HydraulicActuator", "UniaxialPlatform", "ADC",
                                          "SixDofPlatform", "SixDofMotion"}
    # the in-process floor ran the same system as the FMI run
    assert u["final_rel_diff_d"] == 0.0
    assert u["final_rel_diff_c"] < 1e-6
    assert "real-time factor" in r.stdout
    assert all(c["runs"] == 2 for c in rep["cases"].values())  # each case ran twice, kept its faster run
    # the ceiling the FMI calls alone set: the do-nothing FMU's cost times the shipped calls per step
    fl = rep["call_floor_us"]
    assert fl["us_per_call"] > 0
    assert fl["us_per_call"] == pytest.approx((fl["us_set"] + fl["us_get"] + fl["us_do_step"]) / 3)
    for k, case in (("uniaxial", "uniaxial_a"), ("sixdof", "sixdof_a")):
        calls = rep["cases"][case]["calls_per_step"]
        assert rep[k]["rtf_ceiling_fmi_calls"] == pytest.approx(rep[k]["step_s"] / (1e-6 * fl["us_per_call"] * calls))
    assert "cap the real-time factor" in r.stdout


@pytest.mark.parametrize("name,length", SYSTEMS, ids=[n for n, _ in SYSTEMS])
def test_fmpy_ssp_computes_the_same_run(fmu_dir, tmp_path, name, length):
    """fmpy.ssp on the same archive. It applies no parameter binding (the test passes the archive's
    parameter sets, Booleans as 0/1, and checks that its String parameters are the FMU defaults),
    starts every connection at 0 (shakefmu's master does the same with zero_start), labels each row
    with the time its step started, and passes fed-through outputs on as libcosim does. Then AGREE
    of each connector's peak on every output."""
    from fmpy.ssp.simulation import simulate_ssp
    from shakefmu.cosim.ssp import fmpy_parameter_set
    length = int(round(length / FMPY_STEP)) * FMPY_STEP  # a whole number of steps
    spec = spec_copy(tmp_path, fmu_dir, name)
    ssp = pack_ssp(spec, tmp_path, common_step=FMPY_STEP)
    res = simulate_ssp(str(ssp), stop_time=length, step_size=FMPY_STEP, parameter_set=fmpy_parameter_set(ssp))
    s = read_ssd(spec)
    s.algorithm, s.step = "jacobi", FMPY_STEP
    for c in s.components:
        c.decimation = 1
    ours = MemoryRecorder()
    assert Master(s, observers=[ours], zero_start=True, refresh_feedthrough=False).run(length).complete
    assert "identify" in name or moved(ours), "the run is too short to matter"
    n = int(round(length / FMPY_STEP))
    assert len(res) >= n
    outputs = {f"{c.name}.{k.name}" for c in s.components for k in c.connectors if k.kind == "output"}
    compared = 0
    for col in sorted(outputs):
        mine = ours[col][1:n + 1]
        theirs = res[col][:n]
        peak = max(np.max(np.abs(mine)), 1e-300)
        err = np.max(np.abs(theirs - mine)) / peak
        assert err <= AGREE, (col, err)
        compared += 1
    assert compared >= 15
    # and without zero_start the first steps differ: the difference is real, and handled
    if name in ("uniaxial_attc", "sixdof_adc"):
        plain = run(spec, length, common=FMPY_STEP, refresh_feedthrough=False)
        u = [c for c in plain.columns if c.startswith("ctrl.u")][0]
        assert np.max(np.abs(plain[u][1:n + 1] - res[u][:n])) > 0


@pytest.mark.parametrize("name", ["uniaxial_attc", "uniaxial_dfcs_payload"])
def test_fmpy_ssp_runs_the_archive_as_built(fmu_dir, tmp_path, name):
    """fmpy.ssp reads no step hint: at the archive's base step for every component (the controllers
    sample at their Ts all the same, the reference is a look-up), with the archive's parameters, it
    computes what shakefmu's master computes on that archive with fmpy's semantics (zero start, one
    rate), to AGREE; and that is the archive's own run (its reference at its hinted rate) to 1e-9."""
    from fmpy.ssp.simulation import simulate_ssp
    from shakefmu.cosim.ssp import fmpy_parameter_set
    spec = spec_copy(tmp_path, fmu_dir, name)
    ssp = pack_ssp(spec, tmp_path)
    zipfile.ZipFile(ssp).extractall(tmp_path / "x")
    arch = read_ssd(tmp_path / "x" / "SystemStructure.ssd")
    h, length = arch.step, 1.0
    n = int(round(length / h))
    res = simulate_ssp(str(ssp), stop_time=length, step_size=h, parameter_set=fmpy_parameter_set(ssp))
    hinted = MemoryRecorder()
    assert Master(arch, observers=[hinted], zero_start=True, refresh_feedthrough=False).run(length).complete
    for c in arch.components:
        c.decimation = 1
    ours = MemoryRecorder()
    assert Master(arch, observers=[ours], zero_start=True, refresh_feedthrough=False).run(length).complete
    assert moved(ours)
    outputs = {f"{c.name}.{k.name}" for c in arch.components for k in c.connectors if k.kind == "output"}
    for col in sorted(outputs):
        mine, theirs = ours[col][1:n + 1], res[col][:n]
        peak = max(np.max(np.abs(mine)), 1e-300)
        assert np.max(np.abs(theirs - mine)) <= AGREE * peak, col
        if not col.startswith("ground."):  # the look-up's own rows are held at the hinted rate
            assert np.max(np.abs(hinted[col][1:n + 1] - mine)) <= 1e-9 * peak, col
