"""Per-FMU README files generated from the adapters' variable tables and the models' docstrings."""
import importlib
import inspect
import re
from pathlib import Path

from ..fmus import ADAPTERS
from .build import REQUIREMENT, adapter_class

MODEL_MODULES = {
    "HydraulicActuator": "shakefmu.models.hydraulics",
    "UniaxialPlatform": "shakefmu.models.uniaxial",
    "Specimen": "shakefmu.models.specimen",
    "GroundMotion": "shakefmu.signals.reference",
    "DFCS": "shakefmu.control.dfcs",
    "ATTC": "shakefmu.control.attc",
    "SixDofPlatform": "shakefmu.models.sixdof",
    "SixDofMotion": "shakefmu.fmus.sixdof_motion",
    "ADC": "shakefmu.control.sixdof",
    "TVC": "shakefmu.control.sixdof",
}

VALIDATED = {
    "HydraulicActuator": [
        "linear mode with `UniaxialPlatform`: co-simulated FRFs u->xa and u->at equal Nakata eqs. (12)-(13) "
        "under zero-order hold within 0.5 dB / 3 deg, 0.5-50 Hz (`tests/system/test_coupling.py`)",
        "nonlinear mode linearizes to the linear mode at the centre; blocked-piston stall force = A (Ps - Pr) "
        "(`tests/unit/test_models.py`)",
        "oil-column damping of the co-simulated pair = exact coupled eigen-analysis (Gauss-Seidel and Jacobi)"],
    "UniaxialPlatform": [
        "RK4 stepping = exact zero-order-hold discretization of the linear table + base (`tests/unit/test_models.py`)",
        "with the actuator: Nakata eqs. (12)-(13), see HydraulicActuator",
        "end stops contain a full-valve run into the stop; state get/set/serialize reproduces noisy outputs bit for bit"],
    "Specimen": [
        "static base shear = -m a under constant table acceleration; fixed-base frequency of the default "
        "(250 kg, 3 Hz, 2 %) specimen (`tests/unit/test_models.py`)"],
    "GroundMotion": [
        "a, v, d are exact spectral derivatives of one windowed displacement: start and end at rest, "
        "scaled into the stroke limit (`tests/unit/test_signals.py`)",
        "plays the bundled Kobe 1995 record with `fmpy simulate` (`tests/integration/test_fmus.py`)"],
    "DFCS": [
        "the shaping filter times the closed loop equals the low-pass alone (exact inverse), gain margin 6 dB "
        "(`tests/unit/test_control.py`)",
        "the full Kobe 1995 record on the shipped system stays inside stroke, velocity and force limits "
        "(`tests/system/test_run_kobe.py`)"],
    "ATTC": [
        "Kalman gain (scipy DARE in the FMU) equals python-control `dlqe`; with an exact model the estimate "
        "obeys K_xu + K_xx H = H, so the feedback is silent and u = u_ff (`tests/unit/test_attc.py`)",
        "eq. (21) evaluated from the discretized blocks equals the co-simulated closed-loop acceleration FRF "
        "(`tests/system/test_attc.py`)",
        "beats DFCS on every shipped record, bare and with the 250 kg specimen (`shakefmu compare`)"],
    "SixDofPlatform": [
        "forward kinematics inverts the inverse kinematics; the Jacobian equals finite differences of the "
        "lengths; the static forces hold the table at rest; free fall at g; a torque-free body keeps its "
        "angular momentum and energy; M_t^-1 J^T is its response to a force change "
        "(`tests/unit/test_sixdof.py`)",
        "with eight linear actuators, a finite-difference linearization equals the ADC paper's eq. 13 "
        "(`tests/unit/test_sixdof.py`)"],
    "SixDofMotion": [
        "one factor scales every component into the tightest limit, so a record keeps its proportions "
        "(`tests/system/test_sixdof.py`)"],
    "ADC": [
        "P diagonalizes M_t^-1 J^T J; a kp beyond eq. 19 is refused (also by the CLI); the linear closed "
        "loop is decoupled; the matched G_c makes every sampled modal loop alike; no sag at start "
        "(`tests/unit/test_sixdof.py`)",
        "co-simulated FRF (`shakefmu frf`) against the linear model of shakefmu.design.sixdof; far less "
        "X -> Ry coupling than TVC, in the FRF and in a three-component earthquake "
        "(`tests/system/test_sixdof.py`)"],
    "TVC": [
        "per-DOF design keeps 6 dB gain and 45 deg phase margin (`tests/unit/test_sixdof.py`)",
        "co-simulated FRF (`shakefmu frf`) against the linear model of shakefmu.design.sixdof, incl. "
        "its X -> Ry coupling (`tests/system/test_sixdof.py`)"],
}


def _fmt(v):
    if v.start is None:
        return "calculated"
    if isinstance(v.start, float):
        return f"{v.start:.6g}"
    return f"`{v.start}`" if isinstance(v.start, str) else str(v.start)


def rst_to_markdown(text):
    """The reStructuredText of the models' docstrings as Markdown: inline ``:math:`` as ``$...$``,
    ``.. math::`` blocks as ``$$...$$``, underlined section titles as ``###`` headings, double
    backquotes and cross-reference roles as code."""
    lines, out, i = text.splitlines(), [], 0
    while i < len(lines):
        ln = lines[i]
        m = re.match(r"^\.\. math::\s*(.*)$", ln)
        if m:
            block = [m.group(1)] if m.group(1).strip() else []
            i += 1
            while i < len(lines) and (lines[i].startswith((" ", "\t")) or not lines[i].strip()):
                if lines[i].strip():
                    block.append(lines[i].strip())
                elif block:
                    break
                i += 1
            out += ["$$", *block, "$$"]
            continue
        if i + 1 < len(lines) and ln.strip() and re.fullmatch(r"-{3,}|={3,}|~{3,}", lines[i + 1].strip()) \
                and len(lines[i + 1].strip()) >= len(ln.strip()) - 1:
            out.append(f"### {ln.strip()}")
            i += 2
            continue
        out.append(ln)
        i += 1
    md = "\n".join(out)
    md = re.sub(r":math:`([^`]*)`", r"$\1$", md)
    md = re.sub(r":(?:class|func|meth|mod|attr|data):`~?([^`]*)`", lambda m: f"`{m.group(1).split('.')[-1]}`", md)
    return md.replace("``", "`")


def fmu_readme(name):
    """Markdown README of FMU ``name``."""
    cls = adapter_class(name)
    mod = importlib.import_module(MODEL_MODULES[name])
    lines = [f"# {name}", "", cls.description + ".", "",
             f"Adapter: `shakefmu.fmus.{ADAPTERS[name]}`; model: `{MODEL_MODULES[name]}`. "
             f"Built by `shakefmu build {name}` into `fmus/{name}.fmu` (a build output, not committed).", "",
             "## Requirements", "", REQUIREMENT + " No execution tool is needed (`needsExecutionTool=\"false\"`); "
             "see the project's docs/interop.md, \"What each tool needs\".", "",
             "## Equations", "", rst_to_markdown(inspect.cleandoc(mod.__doc__ or "")), "",
             "## Variables", "", "| name | causality | type | unit | start | depends on | description |",
             "|---|---|---|---|---|---|---|"]
    for v in cls.VARIABLES:
        deps = ", ".join(v.depends) if v.causality == "output" else ""
        lines.append(f"| `{v.name}` | {v.causality} | {v.type} | {v.unit or ''} | {_fmt(v)} | "
                     f"{deps or ('none' if v.causality == 'output' else '')} | {v.description} |")
    lines += ["", "## Validated against", ""] + [f"- {t}" for t in VALIDATED[name]]
    de = cls.default_experiment
    lines += ["", "## Reference result", "",
              f"`fmpy simulate fmus/{name}.fmu` runs the default experiment (0 to {de.stop_time} s, step "
              f"{de.step_size} s) with every input at its start value; the integration tests check that it "
              "completes with finite outputs.", ""]
    return "\n".join(lines)


def write_readmes(root):
    """Write ``<root>/<Name>/README.md`` for every FMU; return the paths."""
    out = []
    for name in ADAPTERS:
        p = Path(root) / name / "README.md"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(fmu_readme(name))
        out.append(p)
    return out
