"""The systems shakefmu ships, defined once in Python and written as SSP files.

``system_specs/*.ssd`` and ``*.ssv`` in the repository are generated from here
(``shakefmu specs``); a test checks they are current. Connectors come from the adapters' variable
tables, plant parameters from the model defaults (docs/design.md section 5), controller parameters from
the designs (:mod:`shakefmu.design`) for the identified models shipped in ``data/identified/``.
"""
import logging
import shutil
from dataclasses import fields
from pathlib import Path

from .cosim.ssp import Component, Connection, Connector, Parameter, System, write_ssd, write_ssv
from .errors import SpecError
from .fmi.build import adapter_class
from .models.hydraulics import ActuatorParams
from .models.specimen import SpecimenParams
from .models.uniaxial import UniaxialParams

log = logging.getLogger(__name__)

#: base exchange step of the plant joint [s]. Gauss-Seidel keeps the oil-column damping exact even
#: at 0.5 ms, but zero-order hold of the force adds half a step of delay to the plant (4.5 deg at
#: 50 Hz for 0.5 ms); at 0.25 ms it is 2.2 deg, inside the 3 deg the plant model must meet
STEP = 2.5e-4
#: the controller and the reference run at 2 kHz (Nakata's control rate)
CONTROL_DECIMATION = 2
DEFAULT_RECORD = "kobe_1995_RSN1106_KJM000.AT2"

#: the components of the shipped systems (their SSDs' element names): the uniaxial table's ...
GROUND, CTRL, PLATFORM, ACTUATOR, SPECIMEN = "ground", "ctrl", "platform", "actuator", "specimen"
#: ... and the 6-DOF table's reference source and eight actuators (CTRL and PLATFORM as above)
MOTION = "ref"
ACTUATORS = tuple(f"act{i + 1}" for i in range(8))


def spec_name(kind, payload=False):
    """A shipped system's name: ``spec_name("uniaxial_attc", payload=True)`` is ``uniaxial_attc_payload``."""
    return f"{kind}{_suffix(payload)}"


def _component(name, model, fmu_dir):
    cls = adapter_class(model)
    cons = [Connector(v.name, v.causality, v.type, v.unit if v.type == "Real" else "")
            for v in cls.VARIABLES if v.causality in ("input", "output")]
    return Component(name=name, source=f"{fmu_dir}/{model}.fmu", connectors=cons)


def _params(component, model, values):
    table = {v.name: v for v in adapter_class(model).VARIABLES}
    out = []
    for k, val in values.items():
        v = table[k]
        out.append(Parameter(component, k, val, v.type, v.unit if v.type == "Real" else ""))
    return out


def _dataclass_values(obj, skip=()):
    return {f.name: getattr(obj, f.name) for f in fields(obj) if f.name not in skip}


def params_of(system, component, cls, overrides=(), names=None):
    """A model's parameter set read back from a system: the inverse of how the catalogue writes it.

    Parameters
    ----------
    system : shakefmu.cosim.ssp.System
    component : str
        The component whose bindings are read.
    cls : type
        The parameter dataclass (``ActuatorParams``, ``UniaxialParams``, ``SixDofParams`` ...).
    overrides : iterable of Parameter
        Applied over the system's bindings (those of other components are ignored).
    names : set of str, optional
        Read only these fields.

    Returns
    -------
    object
        ``cls`` with each bound field as its default's type (bool, int, float; a list from the
        elements ``name[1]..name[n]``); fields not bound keep their defaults.
    """
    vals = dict(system.parameter_values(component))
    vals.update({p.name: p.value for p in overrides if p.component == component})
    defaults = cls()
    kw = {}
    for fld in fields(cls):
        n = fld.name
        if names is not None and n not in names:
            continue
        kind = type(getattr(defaults, n))
        if n in vals:
            kw[n] = kind(vals[n]) if kind in (bool, int, float) else vals[n]
        elif f"{n}[1]" in vals:
            k = 1
            while f"{n}[{k}]" in vals:
                k += 1
            kw[n] = [float(vals[f"{n}[{i}]"]) for i in range(1, k)]
    return cls(**kw)


IDENTIFIED_DIR = Path(__file__).parent / "data" / "identified"
#: the checkout's system_specs/ as an installed wheel carries them (setup.py); absent in a checkout
PACKAGED_SPECS = Path(__file__).parent / "data" / "system_specs"
#: the weak stabilizing loop of the identification runs [V/m] (crossover near 0.7 Hz)
IDENT_KP = 50.0


def identified_model(name):
    """The shipped identified model ``data/identified/<name>.json`` (``shakefmu identify`` writes it)."""
    from .design.fit import PlantModel
    path = IDENTIFIED_DIR / f"{name}.json"
    if not path.is_file():
        raise SpecError(f"no identified model {path}; run 'shakefmu identify system_specs/uniaxial_identify"
                        f"{'_payload' if 'payload' in name else ''}.ssd --save'")
    return PlantModel.load(path)


#: the component each plant FMU is in the uniaxial systems
PLANT_COMPONENTS = {"HydraulicActuator": ACTUATOR, "UniaxialPlatform": PLATFORM, "Specimen": SPECIMEN}


def _set_plant(s, plant):
    """Bind ``plant`` ({FMU model name: {parameter: value}}, as :func:`shakefmu.studies.identify.plant_parameters`
    gives it) over the defaults of the uniaxial system ``s``."""
    for model, values in (plant or {}).items():
        comp = PLANT_COMPONENTS.get(model)
        if comp is None or comp not in {c.name for c in s.components}:
            raise SpecError(f"the plant names a {model} the system {s.name} does not have")
        table = {v.name for v in adapter_class(model).VARIABLES if v.causality == "parameter"}
        unknown = sorted(set(values) - table)
        if unknown:
            raise SpecError(f"the plant sets {model} parameter(s) {', '.join(unknown)} it does not have")
        new = _params(comp, model, values)
        names = {q.name for q in new}
        s.parameters = [q for q in s.parameters if not (q.component == comp and q.name in names)] + new


def _uniaxial(name, controller, fmu_dir, payload, description, plant=None):
    """Ground, controller, platform, actuator (and specimen) with the plant parameters set: the
    defaults, then ``plant`` over them."""
    act, plat = ActuatorParams(), UniaxialParams()
    s = System(name=name, step=STEP, algorithm="gauss-seidel", start_time=0.0, stop_time=40.0,
               description=description)
    s.components = [_component(GROUND, "GroundMotion", fmu_dir), _component(CTRL, controller, fmu_dir),
                    _component(PLATFORM, "UniaxialPlatform", fmu_dir),
                    _component(ACTUATOR, "HydraulicActuator", fmu_dir)]
    s.connections = [Connection((PLATFORM, "xa_m"), (CTRL, "xa_m")),
                     Connection((CTRL, "u"), (ACTUATOR, "u")),
                     Connection((PLATFORM, "xa"), (ACTUATOR, "xa")),
                     Connection((PLATFORM, "va"), (ACTUATOR, "va")),
                     Connection((ACTUATOR, "Fa"), (PLATFORM, "Fa"))]
    # the controller samples first (zero computational delay), then the plant joint platform-first
    s.order = [CTRL, PLATFORM, ACTUATOR, GROUND]
    for c in s.components:
        if c.name in (CTRL, GROUND):
            c.decimation = CONTROL_DECIMATION
    s.parameters = (_params(ACTUATOR, "HydraulicActuator", _dataclass_values(act))
                    + _params(PLATFORM, "UniaxialPlatform", _dataclass_values(plat)))
    if payload:
        sp = SpecimenParams()
        s.components.append(_component(SPECIMEN, "Specimen", fmu_dir))
        s.connections += [Connection((PLATFORM, "at"), (SPECIMEN, "at")),
                          Connection((SPECIMEN, "Fs"), (PLATFORM, "Fs"))]
        s.order.insert(3, SPECIMEN)
        vals = {"n_storeys": len(sp.m)}
        for i in range(len(sp.m)):
            vals.update({f"m[{i + 1}]": sp.m[i], f"k[{i + 1}]": sp.k[i], f"c[{i + 1}]": sp.c[i]})
        s.parameters += _params(SPECIMEN, "Specimen", vals)
    _set_plant(s, plant)
    return s


def _suffix(payload):
    return "_payload" if payload else ""


def delta_p_parameters(component, controller, act, lead):
    """The bindings that turn on a controller's load-pressure compensation of the valve command
    (shakefmu.control.valve), with the actuator's pressures and valve.

    Parameters
    ----------
    component : str
        The controller component's name.
    controller : str
        Its FMU model name (``"DFCS"``, ``"ATTC"``).
    act : mapping
        The actuator's ``Ps``, ``Pr`` [Pa], ``valve_order``, ``tau`` [s], ``f_v`` [Hz] and ``zeta_v``.
    lead : bool
        The measured pressure is led by the valve's dynamics (else used as measured).

    Returns
    -------
    list of Parameter
    """
    return _params(component, controller, {"dp_comp": True, "Ps": act["Ps"], "Pr": act["Pr"],
                                           "dp_lead": int(act["valve_order"]) if lead else 0,
                                           "valve_tau": act["tau"], "valve_f": act["f_v"],
                                           "valve_zeta": act["zeta_v"]})


def _delta_p(s, controller, lead):
    """Load-pressure compensation of the valve command, with the actuator's pressures and valve as the
    system sets them; ``lead``: the measured pressure is led by the valve's dynamics."""
    s.connections.append(Connection((ACTUATOR, "pL"), (CTRL, "pL")))
    s.parameters += delta_p_parameters(CTRL, controller, s.parameter_values(ACTUATOR), lead)


def uniaxial_identify(fmu_dir="../fmus", payload=False):
    """The table under a weak displacement loop, no reference: the plant ``shakefmu identify`` excites."""
    s = _uniaxial("uniaxial_identify" + _suffix(payload), "DFCS", fmu_dir, payload,
                  "Uniaxial shake table under a weak displacement loop, for identification")
    # the load pressure, for an identification with the compensation in the loop (identify --compensate)
    s.connections += [Connection((GROUND, "d_pre"), (CTRL, "x_ref")), Connection((ACTUATOR, "pL"), (CTRL, "pL"))]
    s.parameters += (_params(CTRL, "DFCS", {"kp": IDENT_KP, "ki": 0.0, "kd": 0.0})
                     + _params(GROUND, "GroundMotion", {"signal": 2, "amplitude": 0.0}))
    return s


def uniaxial_dfcs(fmu_dir="../fmus", payload=False, model=None, plant=None, design=None):
    """The uniaxial table under DFCS designed from the identified model (optionally with the specimen),
    on the shipped plant or ``plant`` ({FMU model name: {parameter: value}}); ``design`` (a
    :func:`shakefmu.design.dfcs.design_dfcs` result) instead of the default design from the model.

    Returns
    -------
    System
        With its parameters (the ``.ssv`` content) in ``System.parameters``.
    """
    from .design.dfcs import design_dfcs
    model = model or identified_model("uniaxial" + _suffix(payload))
    s = _uniaxial("uniaxial_dfcs" + _suffix(payload), "DFCS", fmu_dir, payload,
                  "Uniaxial shake table (JHU-like) under displacement feedback with command shaping", plant)
    s.connections.append(Connection((GROUND, "d_pre"), (CTRL, "x_ref")))
    design = design if design is not None else design_dfcs(model.tfs()[0], td=model.td)
    # no pressure lead: DFCS's loop puts the displacement sensor's noise into the load pressure, and the
    # lead's high-frequency gain would feed it into the command (El Centro: NRMS 3.93 % -> 4.43 %, PSD
    # metric 3.1e-8 -> 4.3e-8 g2/Hz with the lead; docs/studies.md)
    _delta_p(s, "DFCS", lead=False)
    s.parameters += (_params(CTRL, "DFCS", design.parameters())
                     + _params(GROUND, "GroundMotion", {"record": DEFAULT_RECORD, "preview": design.preview}))
    return s


def uniaxial_attc(fmu_dir="../fmus", payload=False, model=None, plant=None, design=None):
    """The uniaxial table under ATTC designed from the identified model (optionally with the specimen),
    on the shipped plant or ``plant`` ({FMU model name: {parameter: value}}); ``design`` (a
    :func:`shakefmu.design.attc.design_attc` result) instead of the default design from the model."""
    from .design.attc import design_attc
    model = model or identified_model("uniaxial" + _suffix(payload))
    s = _uniaxial("uniaxial_attc" + _suffix(payload), "ATTC", fmu_dir, payload,
                  "Uniaxial shake table (JHU-like) under acceleration trajectory tracking control", plant)
    s.connections += [Connection((GROUND, "v_pre"), (CTRL, "v_ref")),
                      Connection((GROUND, "d_pre"), (CTRL, "d_ref"))]
    design = design if design is not None else design_attc(model, dt=STEP * CONTROL_DECIMATION)
    _delta_p(s, "ATTC", lead=True)
    s.parameters += (_params(CTRL, "ATTC", design.parameters())
                     + _params(GROUND, "GroundMotion", {"record": DEFAULT_RECORD, "preview": design.preview}))
    return s


#: exchange step of the 6-DOF plant joints [s]: Gauss-Seidel, platform first, as for the uniaxial table
SIXDOF_STEP = 2.5e-4
SIXDOF_X, SIXDOF_Y = "kobe_1995_RSN1106_KJM000.AT2", "kobe_1995_RSN1106_KJM090.AT2"
#: the shared records are horizontal only; Z plays 2/3 of the X component, the vertical-to-horizontal
#: ratio the design codes assume, as a stand-in for a vertical record
SIXDOF_VERTICAL_RATIO = 2.0 / 3.0


def _flat(params, names):
    """name -> value, arrays as name[1..n]."""
    out = {}
    for n in names:
        v = getattr(params, n)
        if isinstance(v, (list, tuple)):
            out.update({f"{n}[{k + 1}]": float(x) for k, x in enumerate(v)})
        else:
            out[n] = v
    return out


def sixdof_plant():
    """(SixDofParams, ActuatorParams) of the shipped 6-DOF table (ADC paper Table 1)."""
    from .models.sixdof import SixDofParams, actuator_params
    return SixDofParams(), actuator_params()


def _sixdof(name, controller, fmu_dir, description):
    from dataclasses import replace

    from .design.sixdof import blend_crossover
    from .fmus.sixdof_common import ACTUATOR_MODEL, DOFS, PLATFORM_ARRAYS, PLATFORM_SCALARS
    from .models.sensors import NOISE_A, NOISE_X
    from .models.sixdof import SixDofPlatform
    plat, act = sixdof_plant()
    s = System(name=name, step=SIXDOF_STEP, algorithm="gauss-seidel", start_time=0.0, stop_time=20.0,
               description=description)
    acts = list(ACTUATORS)
    s.components = ([_component(MOTION, "SixDofMotion", fmu_dir), _component(CTRL, controller, fmu_dir),
                     _component(PLATFORM, "SixDofPlatform", fmu_dir)]
                    + [_component(a, "HydraulicActuator", fmu_dir) for a in acts])
    # the controller sees the reference 'preview' s early (its tracking delay; the design sets it)
    for sig in ("a", "v", "d"):
        s.connections += [Connection((MOTION, f"{sig}_pre_{d}"), (CTRL, f"{sig}_ref_{d}")) for d in DOFS]
    for i, a in enumerate(acts):
        k = f"[{i + 1}]"
        s.connections += [Connection((PLATFORM, "xa_m" + k), (CTRL, "xa_m" + k)),
                          Connection((PLATFORM, "aa_m" + k), (CTRL, "aa_m" + k)),
                          Connection((a, "pL"), (CTRL, "pL" + k)),
                          Connection((CTRL, "u" + k), (a, "u")),
                          Connection((PLATFORM, "xa" + k), (a, "xa")),
                          Connection((PLATFORM, "va" + k), (a, "va")),
                          Connection((a, "Fa"), (PLATFORM, "F" + k))]
    # the controller samples first, then the plant joints platform-first (docs/design.md section 4)
    s.order = [CTRL, PLATFORM] + acts + [MOTION]
    for c in s.components:
        if c.name in (CTRL, MOTION):
            c.decimation = CONTROL_DECIMATION
    plat_vals = _flat(plat, [n for n, *_ in PLATFORM_SCALARS] + [n for n, *_ in PLATFORM_ARRAYS])
    s.parameters = _params(PLATFORM, "SixDofPlatform", plat_vals)
    # the actuators start preloaded with the forces that hold the table at rest
    for a, f in zip(acts, SixDofPlatform(plat).static_forces()):
        s.parameters += _params(a, "HydraulicActuator", _dataclass_values(replace(act, pL0=float(f / act.A))))
    s.parameters += _params(CTRL, controller, {**plat_vals, **{n: getattr(act, n) for n, *_ in ACTUATOR_MODEL}})
    # both controllers feed back the same displacement estimate, crossing over where the platform's
    # two sensors are equally noisy
    s.parameters += _params(CTRL, controller, {"f_blend": blend_crossover(NOISE_X, NOISE_A)})
    s.parameters += _params(MOTION, "SixDofMotion", {"record_x": SIXDOF_X, "record_y": SIXDOF_Y,
                                                    "vertical_ratio": SIXDOF_VERTICAL_RATIO})
    return s


def sixdof_adc(fmu_dir="../fmus"):
    """The 6-DOF table under ADC, gains derived from the plant's parameter sets (design_adc)."""
    from .control.sixdof import SixDofModel
    from .design.sixdof import design_adc, tracking_delay
    s = _sixdof("sixdof_adc", "ADC", fmu_dir, "6-DOF shake table (ADC paper Table 1) under acceleration decoupling control")
    model, dt = SixDofModel(*sixdof_plant()), STEP * CONTROL_DECIMATION
    d = design_adc(model, dt)
    s.parameters += _params(CTRL, "ADC", d.parameters())
    s.parameters += _params(MOTION, "SixDofMotion", {"preview": tracking_delay(model, dt, adc=d)})
    return s


def sixdof_tvc(fmu_dir="../fmus"):
    """The 6-DOF table under TVC, tuned per DOF by design_tvc's documented procedure."""
    from .control.sixdof import SixDofModel
    from .design.sixdof import design_tvc, tracking_delay
    s = _sixdof("sixdof_tvc", "TVC", fmu_dir, "6-DOF shake table (ADC paper Table 1) under three-variable control")
    model, dt = SixDofModel(*sixdof_plant()), STEP * CONTROL_DECIMATION
    d = design_tvc(model, dt)
    s.parameters += _params(CTRL, "TVC", d.parameters())
    s.parameters += _params(MOTION, "SixDofMotion", {"preview": tracking_delay(model, dt, tvc=d)})
    return s


SYSTEMS = {"uniaxial_identify": lambda d: uniaxial_identify(d),
           "uniaxial_identify_payload": lambda d: uniaxial_identify(d, payload=True),
           "uniaxial_dfcs": lambda d: uniaxial_dfcs(d),
           "uniaxial_dfcs_payload": lambda d: uniaxial_dfcs(d, payload=True),
           "uniaxial_attc": lambda d: uniaxial_attc(d),
           "uniaxial_attc_payload": lambda d: uniaxial_attc(d, payload=True),
           "sixdof_adc": lambda d: sixdof_adc(d),
           "sixdof_tvc": lambda d: sixdof_tvc(d)}


def write_specs(out_dir, fmu_dir="../fmus", names=None, systems=None):
    """Write ``<name>.ssd`` and ``<name>.ssv`` for the shipped systems; return the ssd paths.

    ``systems`` (name -> callable(fmu_dir) -> System) replaces the shipped set, e.g. designs from
    a new identification.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    table = systems or SYSTEMS
    for name in names or table:
        s = table[name](fmu_dir)
        write_ssv(out_dir / f"{name}.ssv", name, s.parameters)
        write_ssd(out_dir / f"{name}.ssd", s, ssv_name=f"{name}.ssv")
        paths.append(out_dir / f"{name}.ssd")
    return paths


def repo_dir():
    """The source checkout this package runs from, if any (the home of ``fmus/`` and
    ``system_specs/``), else None (an installed package).

    Returns
    -------
    Path or None
    """
    root = Path(__file__).resolve().parents[2]
    return root if (root / "system_specs").is_dir() else None


def system_spec(name_or_path, checkout=None):
    """The .ssd of a system: ``name_or_path`` itself if it is a file, else the shipped system of that
    name -- the checkout's ``system_specs/<name>.ssd`` when shakefmu runs from one, otherwise a copy
    of the same files (an installed wheel carries them) under ``$SHAKEFMU_CACHE_DIR`` (default
    ``~/.cache/shakefmu``) ``/systems/<version>/system_specs``, whose FMUs are built next to it when it
    first runs.

    Parameters
    ----------
    name_or_path : str or Path
    checkout : Path or None
        The source checkout to look in (default: the one this package runs from, if any).

    Raises
    ------
    SpecError
        Naming the closest shipped systems, and all of them.
    """
    import os
    from .version import __version__
    from .errors import not_found
    p = Path(os.fspath(name_or_path))
    if p.is_file():
        return p
    if str(p) != p.name or p.suffix == ".ssd":  # a path, not a name: say it is not there
        raise SpecError(f"cannot read {p}: no such file")
    name = p.name
    if name not in SYSTEMS:
        raise SpecError(not_found("system", name, list(SYSTEMS), ".ssd file"))
    own = Path(checkout if checkout is not None else Path(__file__).resolve().parents[2]) / "system_specs" / \
        f"{name}.ssd"
    if own.is_file():
        return own
    root = Path(os.environ.get("SHAKEFMU_CACHE_DIR") or Path.home() / ".cache" / "shakefmu")
    d = root / "systems" / __version__ / "system_specs"
    ssd = d / f"{name}.ssd"
    packaged = [PACKAGED_SPECS / f"{name}{ext}" for ext in (".ssd", ".ssv")]
    if all(f.is_file() for f in packaged):  # a wheel's copy of the checkout's files: the same system
        d.mkdir(parents=True, exist_ok=True)
        for f in packaged:
            if not (d / f.name).is_file() or (d / f.name).read_bytes() != f.read_bytes():
                shutil.copyfile(f, d / f.name)
    elif not ssd.is_file():
        log.info("no packaged spec of %s: writing it from the catalogue into %s", name, d)
        write_specs(d, fmu_dir="../fmus", names=[name])
    return ssd

