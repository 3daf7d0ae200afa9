"""A lab's own table: identify it with --param, design for it, and the written specs hold that plant."""
import pytest

from conftest import ROOT
from helpers import cli_main as cli, spec_copy
from shakefmu.cosim.ssp import read_ssd
from shakefmu.design.fit import PlantModel


import math

#: a 400 kg, 4 Hz, 3 % specimen as the FMU takes it (k = m (2 pi f)^2, c = 2 zeta sqrt(k m))
_K = 400 * (2 * math.pi * 4) ** 2
_C = 2 * 0.03 * math.sqrt(_K * 400)


@pytest.mark.parametrize("spec,args,expected", [
    ("uniaxial_identify", ["--param", "actuator.beta=5e8", "--param", "platform.mt=300", "--param", "platform.kb=8e8"],
     {"actuator.beta": 5e8, "platform.mt": 300.0, "platform.kb": 8e8}),
    ("uniaxial_identify_payload", ["--param", "actuator.beta=5e8", "--specimen", "400,4,0.03"],
     {"actuator.beta": 5e8, "specimen.m[1]": 400.0, "specimen.k[1]": _K, "specimen.c[1]": _C}),
])
@pytest.mark.slow
def test_design_writes_the_identified_plant_into_every_spec(tmp_path, fmu_dir, spec, args, expected):
    """Identify a table unlike the shipped one (--param, and a specimen by mass, frequency and
    damping), design: every plant parameter of both written specs (actuator, platform, specimen)
    is the identified plant's, the overrides included, and design says which differ from the
    shipped table."""
    r = cli(["identify", spec_copy(tmp_path, fmu_dir, spec), "--duration", "30", "--out", tmp_path / "id", "-q"]
            + args, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    model_json = next((tmp_path / "id").glob("*.json"))
    plant = PlantModel.load(model_json).meta["plant"]
    ident = {(p.component, p.name): p.value for p in read_ssd(ROOT / "system_specs" / f"{spec}.ssd").parameters
             if p.component in ("actuator", "platform", "specimen")}
    for k, v in expected.items():
        assert ident.get(tuple(k.split(".", 1))) != pytest.approx(v), f"{k} is the shipped value: no test"
        ident[tuple(k.split(".", 1))] = v
    comp = {"HydraulicActuator": "actuator", "UniaxialPlatform": "platform", "Specimen": "specimen"}
    assert {(comp[m], k): v for m, vals in plant.items() for k, v in vals.items()} == pytest.approx(ident)
    r = cli(["design", model_json, "--out", tmp_path / "specs", "--fmu-dir", fmu_dir], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    for k, v in expected.items():
        assert f"{k}={v:g}" in r.stdout, r.stdout
    written = sorted((tmp_path / "specs").glob("*.ssd"))
    assert len(written) == 2
    for ssd in written:
        got = {(p.component, p.name): p.value for p in read_ssd(ssd).parameters
               if p.component in ("actuator", "platform", "specimen")}
        assert got == pytest.approx(ident), ssd.name


def test_a_specimen_by_frequency_and_damping_is_checked():
    from shakefmu.cosim.execution import specimen_params
    from shakefmu.errors import ConfigurationError, SpecError
    got = [(p.component, p.name, p.value, p.type) for p in specimen_params("400,4,0.03")]
    assert got == [("specimen", "n_storeys", 1, "Integer"), ("specimen", "m[1]", 400.0, "Real"),
                   ("specimen", "k[1]", _K, "Real"), ("specimen", "c[1]", _C, "Real")]
    with pytest.raises(SpecError, match="MASS,FREQ,ZETA"):
        specimen_params("400,4")
    with pytest.raises(ConfigurationError, match="must be > 0"):
        specimen_params("400,-4,0.03")


@pytest.mark.slow
def test_design_plant_from_another_spec_and_a_clear_error_without_one(tmp_path, fmu_dir):
    """--plant SPEC puts that spec's plant in; a model that names no readable plant is refused."""
    import json
    model = sorted((ROOT / "src" / "shakefmu" / "data" / "identified").glob("uniaxial.json"))[0]
    other = tmp_path / "lab.ssd"
    src = (ROOT / "system_specs" / "uniaxial_identify.ssd").read_text().replace("../fmus/", f"{fmu_dir}/")
    other.write_text(src)
    ssv = (ROOT / "system_specs" / "uniaxial_identify.ssv").read_text()
    marker = 'name="actuator.beta">\n      <ssv:Real value="'
    assert marker in ssv
    i = ssv.index(marker) + len(marker)
    (tmp_path / "uniaxial_identify.ssv").write_text(ssv[:i] + "450000000.0" + ssv[ssv.index('"', i):])
    r = cli(["design", model, "--plant", other, "--out", tmp_path / "specs"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "actuator.beta=4.5e+08" in r.stdout
    beta = {p.name: p.value for p in read_ssd(tmp_path / "specs" / "uniaxial_attc.ssd").parameters
            if p.component == "actuator"}["beta"]
    assert beta == 4.5e8
    bare = json.loads(model.read_text())
    bare.setdefault("meta", {})["spec"] = str(tmp_path / "gone.ssd")
    bare["meta"].pop("plant", None)
    (tmp_path / "bare.json").write_text(json.dumps(bare))
    r = cli(["design", tmp_path / "bare.json", "--out", tmp_path / "specs2"], tmp_path)
    assert r.returncode == 2 and "--plant SPEC" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_design_writes_the_controllers_its_options_design(tmp_path):
    """--f-lf, --f-fb and --gm-dfcs reach the written specs: the controllers' parameters are the
    designs design prints, not the defaults'."""
    from shakefmu import catalogue
    from shakefmu.design.attc import design_attc
    from shakefmu.design.dfcs import design_dfcs
    model = ROOT / "src" / "shakefmu" / "data" / "identified" / "uniaxial.json"
    m = PlantModel.load(model)
    r = cli(["design", model, "--f-lf", "80", "--f-fb", "3", "--gm-dfcs", "8", "--out", tmp_path], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    dt = catalogue.STEP * catalogue.CONTROL_DECIMATION
    want = {"uniaxial_attc": design_attc(m, dt=dt, f_lf=80.0, f_fb=3.0),
            "uniaxial_dfcs": design_dfcs(m.tfs()[0], td=m.td, gm_db=8.0)}
    default = {"uniaxial_attc": design_attc(m, dt=dt), "uniaxial_dfcs": design_dfcs(m.tfs()[0], td=m.td)}
    for name, d in want.items():
        got = {p.name: p.value for p in read_ssd(tmp_path / f"{name}.ssd").parameters if p.component == "ctrl"}
        assert got["kp"] != pytest.approx(default[name].kp, rel=0.05), "the options change the design: no test"
        for k, v in d.parameters().items():
            if not isinstance(v, (list, tuple)):
                assert got[k] == pytest.approx(v, rel=1e-12), (name, k)
        assert f"kp {d.kp:.{2 if name == 'uniaxial_attc' else 1}f} V/m" in r.stdout


def test_compare_finds_a_designs_specs_whatever_their_suffix(tmp_path):
    """compare --specs DIR with a payload design's output and no --payload: the one spec per controller
    is found; a folder without them names what it looked for and what it has."""
    from shakefmu.studies.uniaxial import spec_for
    from shakefmu.errors import ConfigurationError
    for n in ("uniaxial_attc_payload", "uniaxial_dfcs_payload"):
        (tmp_path / f"{n}.ssd").write_text("")
    assert spec_for(tmp_path, "ATTC").name == "uniaxial_attc_payload.ssd"
    assert spec_for(tmp_path, "DFCS", payload=True).name == "uniaxial_dfcs_payload.ssd"
    empty = tmp_path / "other"
    empty.mkdir()
    (empty / "sixdof_adc.ssd").write_text("")
    with pytest.raises(ConfigurationError, match=r"looked for uniaxial_attc\.ssd.*has sixdof_adc\.ssd"):
        spec_for(empty, "ATTC")


@pytest.mark.slow
def test_identify_from_measured_data_recovers_the_plant(tmp_path, fmu_dir):
    """identify --data on a noisy co-simulated CSV (what a lab's controller would log: command,
    displacement, acceleration): the same model and fit quality as the co-simulated identification
    of those very samples, and the known plant (Nakata eqs. 12-13 of the bare table) in magnitude."""
    import numpy as np
    from shakefmu.studies.identify import analytic_frfs
    spec = spec_copy(tmp_path, fmu_dir, "uniaxial_identify")
    r = cli(["identify", spec, "--duration", "60", "--out", tmp_path / "sim", "--save-data", tmp_path / "lab.csv",
             "-q"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    # the system's identification gives its model the command's hold as its delay; the data, whose
    # loop is unknown, have it fitted unless told (--delay hold: half the data's sample period)
    r = cli(["identify", "--data", tmp_path / "lab.csv", "--columns", "u=u,xa=xa_m,at=at_m", "--out",
             tmp_path / "data", "--delay", "hold", "-q"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "122000 samples at 2000 Hz (61.0 s)" in r.stdout, r.stdout  # 1 s rest + 60 s
    sim, data = PlantModel.load(tmp_path / "sim" / "uniaxial.json"), PlantModel.load(tmp_path / "data" / "lab.json")
    for k in ("xa", "at"):
        for q in ("mag_rms_db", "phase_rms_deg"):
            assert data.quality[k][q] == pytest.approx(sim.quality[k][q], rel=1e-4)
        # against the measured H1, whose scatter this is: 60 s at the default 0.08 V (measured: u -> at
        # 0.117 dB, 1.33 deg RMS; the shipped procedure takes 480 s)
        assert data.quality[k]["mag_rms_db"] < 0.15 and data.quality[k]["phase_rms_deg"] < 1.6
    assert data.noise_xa == pytest.approx(sim.noise_xa, rel=1e-9) and data.noise_at == pytest.approx(sim.noise_at, rel=1e-9)
    f = np.linspace(0.5, 30.0, 300)
    for fitted, true in zip(data.frf(f), analytic_frfs(read_ssd(spec))):
        err_db = 20 * np.log10(np.abs(fitted / true(f)))
        assert np.sqrt(np.mean(err_db ** 2)) < 0.1, np.sqrt(np.mean(err_db ** 2))


def test_identify_data_errors_name_the_problem(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,u,x\n0,1,2\n0.001,1,2\n")
    r = cli(["identify", "--data", bad, "--columns", "u=u,xa=x,at=acc"], tmp_path)
    assert r.returncode == 2 and "no column 'acc'" in r.stderr and "Traceback" not in r.stderr, r.stderr
    r = cli(["identify", "--data", bad, "--columns", "u=u"], tmp_path)
    assert r.returncode == 2 and "must name u, xa and at" in r.stderr, r.stderr
    r = cli(["identify"], tmp_path)
    assert r.returncode == 2 and "SPEC" in r.stderr, r.stderr
    good = tmp_path / "good.csv"
    good.write_text("time,u,xa_m,at_m\n" + "".join(f"{k * 5e-4},0,0,0\n" for k in range(10)))
    r = cli(["identify", "--data", good, "--delay", "soon"], tmp_path)
    assert r.returncode == 2 and "--delay 'soon'" in r.stderr and "Traceback" not in r.stderr, r.stderr
    r = cli(["identify", "--data", good, "--compensate", "led"], tmp_path)
    assert r.returncode == 2 and "no --compensate" in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.slow
def test_run_and_compare_score_a_run_alike(tmp_path, fmu_dir):
    """One scoring path: `run --json` (with or without a thinned CSV) and compare's run_metrics give
    the same Table-1 numbers for the same run, and say the rate and noise seed they used."""
    import json
    from shakefmu.studies.uniaxial import run_metrics
    spec = spec_copy(tmp_path, fmu_dir, "uniaxial_attc")
    record = ROOT / "src" / "shakefmu" / "data" / "records" / "kobe_1995_RSN1106_KJM000.AT2"
    got = []
    for every in (1, 20):
        r = cli(["run", spec, "--record", record, "--stop-time", "8", "--every", every, "--out", tmp_path / f"r{every}.csv",
                 "--json", tmp_path / f"r{every}.json", "-q"], tmp_path)
        assert r.returncode == 0, r.stderr[-2000:]
        got.append(json.loads((tmp_path / f"r{every}.json").read_text()))
    m, _ = run_metrics(spec, record, stop_time=8.0)
    for g in got:
        assert g["score_rate_hz"] == m["score_rate_hz"] == 2000.0 and g["noise_seed"] == m["noise_seed"] == 1
        for k in ("rms_time_g", "rms_freq_g2hz", "nrms_pct", "peak_err_g"):
            assert g[k] == pytest.approx(m[k], rel=1e-12), k
    assert m["nrms_pct"] > 0
