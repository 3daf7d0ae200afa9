"""The systems shakefmu ships, defined once in Python and written as SSP files.

``system_specs/*.ssd`` and ``*.ssv`` in the repository are generated from here
(``shakefmu specs``); a test checks they are current. Connectors come from the adapters' variable
tables, parameter values from the model defaults (DESIGN.md section 5) and the DFCS design.
"""
from dataclasses import fields
from pathlib import Path

from .cosim.ssp import Component, Connection, Connector, Parameter, System, write_ssd, write_ssv
from .design.dfcs import design_dfcs
from .fmi.build import adapter_class
from .models.hydraulics import ActuatorParams
from .models.specimen import SpecimenParams
from .models.uniaxial import UniaxialParams

#: base exchange step of the plant joint [s]. Gauss-Seidel keeps the oil-column damping exact even
#: at 0.5 ms, but zero-order hold of the force adds half a step of delay to the plant (4.5 deg at
#: 50 Hz for 0.5 ms); at 0.25 ms it is 2.2 deg, inside the 3 deg the plant model must meet
STEP = 2.5e-4
#: the controller and the reference run at 2 kHz (Nakata's control rate)
CONTROL_DECIMATION = 2
DEFAULT_RECORD = "kobe_1995_RSN1106_KJM000.AT2"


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


def uniaxial_dfcs(fmu_dir="../fmus", payload=False):
    """The uniaxial table under DFCS (optionally carrying the 250 kg, 3 Hz, 2 % specimen).

    Returns
    -------
    System
        With its parameters (the ``.ssv`` content) in ``System.parameters``.
    """
    act, plat = ActuatorParams(), UniaxialParams()
    name = "uniaxial_dfcs_payload" if payload else "uniaxial_dfcs"
    s = System(name=name, step=STEP, algorithm="gauss-seidel", start_time=0.0, stop_time=40.0,
               description="Uniaxial shake table (JHU-like) under displacement feedback with command shaping")
    s.components = [_component("ground", "GroundMotion", fmu_dir), _component("dfcs", "DFCS", fmu_dir),
                    _component("platform", "UniaxialPlatform", fmu_dir),
                    _component("actuator", "HydraulicActuator", fmu_dir)]
    s.connections = [Connection(("ground", "d_ref"), ("dfcs", "x_ref")),
                     Connection(("platform", "xa_m"), ("dfcs", "xa_m")),
                     Connection(("dfcs", "u"), ("actuator", "u")),
                     Connection(("platform", "xa"), ("actuator", "xa")),
                     Connection(("platform", "va"), ("actuator", "va")),
                     Connection(("actuator", "Fa"), ("platform", "Fa"))]
    # the controller samples first (zero computational delay), then the plant joint platform-first
    s.order = ["dfcs", "platform", "actuator", "ground"]
    for c in s.components:
        if c.name in ("dfcs", "ground"):
            c.decimation = CONTROL_DECIMATION
    design = design_dfcs(act=act, plat=plat)
    s.parameters = (_params("actuator", "HydraulicActuator", _dataclass_values(act))
                    + _params("platform", "UniaxialPlatform", _dataclass_values(plat))
                    + _params("dfcs", "DFCS", design.parameters())
                    + _params("ground", "GroundMotion", {"record": DEFAULT_RECORD}))
    if payload:
        sp = SpecimenParams()
        s.components.append(_component("specimen", "Specimen", fmu_dir))
        s.connections += [Connection(("platform", "at"), ("specimen", "at")),
                          Connection(("specimen", "Fs"), ("platform", "Fs"))]
        s.order.insert(3, "specimen")
        vals = {"n_storeys": len(sp.m)}
        for i in range(len(sp.m)):
            vals.update({f"m[{i + 1}]": sp.m[i], f"k[{i + 1}]": sp.k[i], f"c[{i + 1}]": sp.c[i]})
        s.parameters += _params("specimen", "Specimen", vals)
    return s


SYSTEMS = {"uniaxial_dfcs": lambda d: uniaxial_dfcs(d),
           "uniaxial_dfcs_payload": lambda d: uniaxial_dfcs(d, payload=True)}


def write_specs(out_dir, fmu_dir="../fmus", names=None):
    """Write ``<name>.ssd`` and ``<name>.ssv`` for the shipped systems; return the ssd paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in names or SYSTEMS:
        s = SYSTEMS[name](fmu_dir)
        write_ssv(out_dir / f"{name}.ssv", name, s.parameters)
        write_ssd(out_dir / f"{name}.ssd", s, ssv_name=f"{name}.ssv")
        paths.append(out_dir / f"{name}.ssd")
    return paths
