"""SSP 1.0 system descriptions: read and validate ``.ssd`` / ``.ssv`` files, and write them.

Validation uses the SSP 1.0 XSDs that fmpy ships. fmpy's own reader is not used because it only
opens ``.ssp`` archives and drops what a master needs: connector units, parameter bindings relative
to the ``.ssd`` file, and the co-simulation annotation. That annotation
(``<ssc:Annotation type="org.shakefmu.cosim">``) declares the step, the algorithm, the Gauss-Seidel
order and per-component decimation, so a system says how it must be run::

    <sfm:CoSimulation xmlns:sfm="urn:shakefmu:cosim:1" step="0.0005" algorithm="gauss-seidel"
                      order="dfcs platform actuator ground">
      <sfm:Rate component="dfcs" decimation="1"/>
    </sfm:CoSimulation>
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from pathlib import Path

from lxml import etree

from ..errors import SpecError
from ..fmi.units import base_unit, literal

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "sfm": "urn:shakefmu:cosim:1",
}
ANNOTATION_TYPE = "org.shakefmu.cosim"
ALGORITHMS = ("gauss-seidel", "jacobi")


def _schema(name):
    import fmpy.ssp.ssd as fssd
    return etree.XMLSchema(file=os.path.join(os.path.dirname(fssd.__file__), "schema", name))


@dataclass
class Connector:
    """A component's connector as the SSD declares it.

    Attributes
    ----------
    name : str
        The FMU variable.
    kind : str
        ``"input"``, ``"output"`` or ``"parameter"``.
    type : str
        ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"String"``.
    unit : str
        Its unit ("" if the SSD declares none).
    """

    name: str
    kind: str
    type: str = "Real"
    unit: str = ""


@dataclass
class Component:
    """One FMU instance of a system.

    Attributes
    ----------
    name : str
        The instance name (``ctrl``, ``platform`` ...).
    source : str
        The FMU as the SSD writes it (relative to the .ssd).
    path : Path or None
        The resolved FMU file.
    connectors : list of Connector
        What the SSD declares of it.
    decimation : int
        It steps every ``decimation`` base steps of the system, with that many times the step.
    """

    name: str
    source: str
    path: Path = None
    connectors: list = field(default_factory=list)
    decimation: int = 1


@dataclass
class Connection:
    """An output driving an input.

    Attributes
    ----------
    start, end : tuple of str
        ``(component, variable)`` of the output and of the input.
    """

    start: tuple
    end: tuple

    def __str__(self):
        return f"{self.start[0]}.{self.start[1]} -> {self.end[0]}.{self.end[1]}"


@dataclass
class Parameter:
    """A parameter value bound to a component's variable.

    Attributes
    ----------
    component, name : str
        Where it goes.
    value : bool, int, float or str
        The value, of ``type``.
    type : str
        ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"String"``.
    unit : str
        The unit the value is given in ("" if none is said).
    origin : str
        The file (and binding) it came from, for messages.
    """

    component: str
    name: str
    value: object
    type: str = "Real"
    unit: str = ""
    origin: str = ""



#: the FMI type of each Python type a parameter value may have
_TYPE_OF = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}


def parameter_from_text(text, origin="--param"):
    """An override written ``component.name=value`` (a ``--param``) as a :class:`Parameter`.

    Parameters
    ----------
    text : str
        ``component.name=value``; the value is read as a bool (``true``/``false``), an int, a
        float or else a string.
    origin : str
        Where it came from, for messages.

    Returns
    -------
    Parameter

    Raises
    ------
    SpecError
        If ``text`` is not of that form, or its number is not finite.
    """
    key, eq, raw = text.partition("=")
    comp, _, name = key.strip().partition(".")
    if not (eq and comp and name):
        raise SpecError(f"{origin} {text!r}: expected component.name=value")
    raw = raw.strip()
    if raw.lower() in ("true", "false"):
        return Parameter(comp, name, raw.lower() == "true", "Boolean", "", origin)
    try:
        return Parameter(comp, name, int(raw), "Integer", "", origin)
    except ValueError:
        pass
    try:
        v = float(raw)
    except ValueError:
        return Parameter(comp, name, raw, "String", "", origin)
    if not math.isfinite(v):
        raise SpecError(f"{origin} {text!r}: value must be finite")
    return Parameter(comp, name, v, "Real", "", origin)


def parameter_from_value(key, value, origin="params"):
    """An override given as ``{"component.name": value}`` as a :class:`Parameter`, typed by the
    value (a numpy scalar counts as the Python number it holds).

    Parameters
    ----------
    key : str
        ``component.name``.
    value : bool, int, float or str
        Its type is the parameter's.
    origin : str
        For messages (default ``params``, the API's keyword).

    Returns
    -------
    Parameter
        Typed ``Boolean``, ``Integer``, ``Real`` or ``String`` after the value.

    Raises
    ------
    SpecError
        If the key is not ``component.name``, or the value is none of those types or not finite.
    """
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    comp, _, name = str(key).partition(".")
    if not (comp and name) or type(value) not in _TYPE_OF:
        raise SpecError(f"{origin}: {key!r}: {value!r} must be 'component.name': a bool, int, float or str")
    if type(value) is float and not math.isfinite(value):
        raise SpecError(f"{origin}: {key!r}: value must be finite, got {value!r}")
    return Parameter(comp, name, value, _TYPE_OF[type(value)], "", origin)


def as_parameters(params, origin=None):
    """Overrides as Parameters, from any of the forms shakefmu takes them in.

    Parameters
    ----------
    params : dict or iterable
        ``{"component.name": value}`` (:func:`parameter_from_value`), or ``component.name=value``
        strings (:func:`parameter_from_text`) and Parameters, which pass as they are.
    origin : str, optional
        Where they came from, for messages (default ``params`` for a dict, ``--param`` for text).

    Returns
    -------
    list of Parameter
    """
    if isinstance(params, dict):
        return [parameter_from_value(k, v, origin or "params") for k, v in params.items()]
    return [parameter_from_text(p, origin or "--param") if isinstance(p, str) else p for p in params]


@dataclass
class System:
    """A system of FMU components and how to co-simulate it.

    Attributes
    ----------
    name : str
        The system's name.
    components : list of Component
    connections : list of Connection
    parameters : list of Parameter
        The bindings, applied in order.
    step : float
        The base communication step [s].
    algorithm : str
        ``"gauss-seidel"`` (in ``order``) or ``"jacobi"``.
    order : list of str
        The Gauss-Seidel order of the components.
    start_time, stop_time : float
        The default experiment [s].
    path : Path or None
        The .ssd it was read from.
    description : str
    """

    name: str
    components: list = field(default_factory=list)
    connections: list = field(default_factory=list)
    parameters: list = field(default_factory=list)
    step: float = 5e-4
    algorithm: str = "gauss-seidel"
    order: list = field(default_factory=list)
    start_time: float = 0.0
    stop_time: float = 1.0
    path: Path = None
    description: str = ""

    def component(self, name):
        """The :class:`Component` called ``name``.

        Parameters
        ----------
        name : str

        Returns
        -------
        Component

        Raises
        ------
        SpecError
            If the system has none of that name.
        """
        for c in self.components:
            if c.name == name:
                return c
        raise SpecError(f"{self.path or self.name}: no component named {name!r}")

    def parameter_values(self, component):
        """The parameter bindings of one component.

        Parameters
        ----------
        component : str
            The component's name.

        Returns
        -------
        dict
            ``{variable: value}``, the later of two bindings of a variable winning.
        """
        return {p.name: p.value for p in self.parameters if p.component == component}

    def check(self):
        """Structural checks that need no FMU (names, order, step, decimation)."""
        where = self.path or self.name
        names = [c.name for c in self.components]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SpecError(f"{where}: duplicate component name(s) {', '.join(dup)}")
        if not self.components:
            raise SpecError(f"{where}: the system has no components")
        if not (isinstance(self.step, (int, float)) and math.isfinite(self.step) and self.step > 0):
            raise SpecError(f"{where}: step must be > 0, got {self.step}")
        if not (math.isfinite(self.start_time) and math.isfinite(self.stop_time)):
            raise SpecError(f"{where}: start and stop time must be finite")
        if self.stop_time <= self.start_time:
            raise SpecError(f"{where}: stop time {self.stop_time} s is not after start time {self.start_time} s")
        if self.algorithm not in ALGORITHMS:
            raise SpecError(f"{where}: algorithm must be one of {ALGORITHMS}, got {self.algorithm!r}")
        if self.algorithm == "gauss-seidel":
            missing = [n for n in names if n not in self.order]
            extra = [n for n in self.order if n not in names]
            if missing or extra or len(set(self.order)) != len(self.order):
                raise SpecError(f"{where}: the Gauss-Seidel order must list every component exactly once "
                                f"(missing {missing}, unknown {extra})")
        for c in self.components:
            if int(c.decimation) != c.decimation or c.decimation < 1:
                raise SpecError(f"{where}: decimation of {c.name} must be an integer >= 1, got {c.decimation}")
        for con in self.connections:
            for comp, _ in (con.start, con.end):
                if comp not in names:
                    raise SpecError(f"{where}: connection {con} names unknown component {comp!r}")
        ends = [con.end for con in self.connections]
        dup_in = sorted({f"{a}.{b}" for a, b in ends if ends.count((a, b)) > 1})
        if dup_in:
            raise SpecError(f"{where}: input(s) driven by more than one connection: {', '.join(dup_in)}")
        return self


# -- reading ---------------------------------------------------------------------------------------
def _parse(path, schema_name):
    path = Path(path)
    try:
        tree = etree.parse(str(path))
    except OSError as e:
        raise SpecError(f"cannot read {path}: {e}") from None
    except etree.XMLSyntaxError as e:
        raise SpecError(f"{path}: malformed XML: {e}") from None
    schema = _schema(schema_name)
    if not schema.validate(tree):
        errs = "; ".join(f"line {e.line}: {e.message}" for e in list(schema.error_log)[:5])
        raise SpecError(f"{path}: not a valid SSP 1.0 file ({schema_name}): {errs}")
    return tree.getroot()


def _typed(el):
    for t in ("Real", "Integer", "Boolean", "String", "Enumeration"):
        e = el.find(f"ssc:{t}", NS)
        if e is None:
            e = el.find(f"ssv:{t}", NS)
        if e is not None:
            return t, e
    return "Real", None


def _value(typ, text, where):
    try:
        if typ == "Real":
            v = float(text)
            if not math.isfinite(v):
                raise ValueError
            return v
        if typ == "Integer":
            return int(text)
        if typ == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError
            return text in ("true", "1")
        return text
    except (TypeError, ValueError):
        raise SpecError(f"{where}: invalid {typ} value {text!r}") from None


def read_ssv(path, component=None, prefix=""):
    """Parameters of an ``.ssv`` file, validated against the SSP 1.0 schema.

    Parameters
    ----------
    path : str or Path
        The file.
    component : str, optional
        For a component-level binding: the component its bare variable names belong to (else the
        names are ``component.variable``).
    prefix : str
        A binding's prefix, stripped from the names.

    Returns
    -------
    list of Parameter

    Raises
    ------
    SpecError
        Naming the file and parameter for a schema violation or a value of the wrong type.
    """
    path = Path(path)
    root = _parse(path, "SystemStructureParameterValues.xsd")
    out = []
    for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typ, e = _typed(p)
        where = f"{path}: parameter {name!r}"
        value = _value(typ, e.get("value"), where)
        if prefix:
            if not name.startswith(prefix):
                continue
            name = name[len(prefix):]
        if component is None:
            if "." not in name:
                raise SpecError(f"{where}: a system-level parameter needs a 'component.variable' name")
            comp, var = name.split(".", 1)
        else:
            comp, var = component, name
        unit = e.get("unit") or "" if typ == "Real" else ""
        out.append(Parameter(comp, var, value, typ, unit, str(path)))
    return out


def read_ssd(path: str | os.PathLike) -> System:
    """Read and validate an ``.ssd`` file, with its parameter bindings and co-simulation annotation.

    Parameters
    ----------
    path : str or Path
        The file; FMU sources and bindings are resolved relative to it.

    Returns
    -------
    System

    Raises
    ------
    SpecError
        Naming the file for a schema violation, a missing binding or a bad annotation.
    """
    path = Path(path).resolve()
    root = _parse(path, "SystemStructureDescription.xsd")
    base = path.parent
    sysel = root.find("ssd:System", NS)
    system = System(name=sysel.get("name"), path=path, description=sysel.get("description") or "")
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        system.start_time = float(de.get("startTime", 0.0))
        if de.get("stopTime") is not None:
            system.stop_time = float(de.get("stopTime"))
    decim = {}
    ann = [a for a in root.findall("ssd:Annotations/ssc:Annotation", NS) if a.get("type") == ANNOTATION_TYPE]
    if ann:
        cs = ann[0].find("sfm:CoSimulation", NS)
        if cs is None:
            raise SpecError(f"{path}: annotation {ANNOTATION_TYPE} has no sfm:CoSimulation element")
        try:
            system.step = float(cs.get("step"))
        except (TypeError, ValueError):
            raise SpecError(f"{path}: co-simulation step {cs.get('step')!r} is not a number") from None
        system.algorithm = cs.get("algorithm", "gauss-seidel")
        system.order = (cs.get("order") or "").split()
        for r in cs.findall("sfm:Rate", NS):
            try:
                decim[r.get("component")] = int(r.get("decimation"))
            except (TypeError, ValueError):
                raise SpecError(f"{path}: decimation of {r.get('component')} must be an integer, "
                                f"got {r.get('decimation')!r}") from None
    for c in sysel.findall("ssd:Elements/ssd:Component", NS):
        comp = Component(name=c.get("name"), source=c.get("source"))
        comp.path = (base / comp.source).resolve()
        comp.decimation = decim.pop(comp.name, 1)
        for k in c.findall("ssd:Connectors/ssd:Connector", NS):
            typ, e = _typed(k)
            unit = (e.get("unit") or "") if (e is not None and typ == "Real") else ""
            comp.connectors.append(Connector(k.get("name"), k.get("kind"), typ, unit))
        for b in c.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            system.parameters += _binding(b, base, path, component=comp.name)
        system.components.append(comp)
    names = [c.name for c in system.components]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SpecError(f"{path}: duplicate component name(s) {', '.join(dup)}")
    if decim:
        raise SpecError(f"{path}: decimation given for unknown component(s) {sorted(decim)}")
    if not ann:
        system.order = [c.name for c in system.components]
    for b in sysel.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        system.parameters += _binding(b, base, path)
    for c in sysel.findall("ssd:Connections/ssd:Connection", NS):
        if c.get("startElement") is None or c.get("endElement") is None:
            raise SpecError(f"{path}: connections to system connectors are not supported "
                            f"({c.get('startConnector')} -> {c.get('endConnector')})")
        system.connections.append(Connection((c.get("startElement"), c.get("startConnector")),
                                             (c.get("endElement"), c.get("endConnector"))))
    return system.check()


def _binding(b, base, ssd_path, component=None):
    src = b.get("source")
    prefix = b.get("prefix") or ""
    params = []
    if src:
        params += read_ssv((base / src).resolve(), component=component, prefix=prefix)
    for ps in b.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
        for p in ps.findall("ssv:Parameters/ssv:Parameter", NS):
            typ, e = _typed(p)
            name = p.get("name")
            where = f"{ssd_path}: inline parameter {name!r}"
            comp, var = (component, name) if component else name.split(".", 1)
            params.append(Parameter(comp, var, _value(typ, e.get("value"), where), typ,
                                    (e.get("unit") or "") if typ == "Real" else "", str(ssd_path)))
    return params


# -- writing ---------------------------------------------------------------------------------------
def _q(prefix, tag):
    return etree.QName(NS[prefix], tag)


def _units_el(parent_prefix, units):
    el = etree.Element(_q(parent_prefix, "Units"))
    for u in sorted(units):
        ue = etree.SubElement(el, _q("ssc", "Unit"), name=u)
        etree.SubElement(ue, _q("ssc", "BaseUnit"), {k: str(e) for k, e in base_unit(u).items()})
    return el


def write_ssv(path, name, parameters, component_level=False):
    """Write parameters as an ``.ssv`` file (validated against the schema).

    Parameters
    ----------
    path : str or Path
        The file to write.
    name : str
        The parameter set's name.
    parameters : list of Parameter
    component_level : bool
        Bare variable names, for a component's own binding (else ``component.variable``).
    """
    root = etree.Element(_q("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
                         version="1.0", name=name)
    ps = etree.SubElement(root, _q("ssv", "Parameters"))
    units = set()
    for p in parameters:
        pe = etree.SubElement(ps, _q("ssv", "Parameter"), name=p.name if component_level else f"{p.component}.{p.name}")
        attrs = {"value": literal(p.value, p.type)}
        if p.type == "Real" and p.unit:
            attrs["unit"] = p.unit
            units.add(p.unit)
        etree.SubElement(pe, _q("ssv", p.type), attrs)
    if units:
        root.append(_units_el("ssv", units))
    _write(root, path, "SystemStructureParameterValues.xsd")


def write_ssd(path, system, ssv_name=None):
    """Write a system as an ``.ssd`` file (validated against the schema).

    Parameters
    ----------
    path : str or Path
        The file to write.
    system : System
        Its FMU sources are written as ``Component.source`` gives them.
    ssv_name : str, optional
        A parameter file to bind at system level (relative to ``path``).
    """
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv")}, version="1.0", name=system.name)
    se = etree.SubElement(root, _q("ssd", "System"), name=system.name)
    if system.description:
        se.set("description", system.description)
    els = etree.SubElement(se, _q("ssd", "Elements"))
    units = set()
    for c in system.components:
        ce = etree.SubElement(els, _q("ssd", "Component"), name=c.name, source=c.source,
                              type="application/x-fmu-sharedlibrary")
        ks = etree.SubElement(ce, _q("ssd", "Connectors"))
        for k in c.connectors:
            ke = etree.SubElement(ks, _q("ssd", "Connector"), name=k.name, kind=k.kind)
            attrs = {}
            if k.type == "Real" and k.unit:
                attrs["unit"] = k.unit
                units.add(k.unit)
            etree.SubElement(ke, _q("ssc", k.type), attrs)
    if system.connections:
        cs = etree.SubElement(se, _q("ssd", "Connections"))
        for con in system.connections:
            etree.SubElement(cs, _q("ssd", "Connection"), startElement=con.start[0], startConnector=con.start[1],
                             endElement=con.end[0], endConnector=con.end[1])
    if ssv_name:
        pb = etree.Element(_q("ssd", "ParameterBindings"))
        etree.SubElement(pb, _q("ssd", "ParameterBinding"), source=ssv_name)
        se.insert(0, pb)  # TElement order: Connectors, ElementGeometry, ParameterBindings, then Elements
    if units:
        root.append(_units_el("ssd", units))
    etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(float(system.start_time)),
                     stopTime=repr(float(system.stop_time)))
    anns = etree.SubElement(root, _q("ssd", "Annotations"))
    an = etree.SubElement(anns, _q("ssc", "Annotation"), type=ANNOTATION_TYPE)
    cse = etree.SubElement(an, _q("sfm", "CoSimulation"), nsmap={"sfm": NS["sfm"]}, step=repr(float(system.step)),
                           algorithm=system.algorithm, order=" ".join(system.order))
    for c in system.components:
        if c.decimation != 1:
            etree.SubElement(cse, _q("sfm", "Rate"), component=c.name, decimation=str(c.decimation))
    _write(root, path, "SystemStructureDescription.xsd")


def _write(root, path, schema_name):
    schema = _schema(schema_name)
    tree = etree.ElementTree(root)
    if not schema.validate(tree):
        raise SpecError(f"internal error: generated {path} does not validate: {schema.error_log}")
    etree.indent(tree, space="  ")
    data = etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    Path(path).write_bytes(data)


# -- archives --------------------------------------------------------------------------------------
def pack_ssp(ssd_path, dest_dir, common_step=None):
    """Pack a system into an SSP 1.0 archive that other masters read as shakefmu does.

    ``SystemStructure.ssd`` sits at the root, the FMUs under ``resources/``. Every parameter of the
    system (its system-level and component-level bindings, as shakefmu applies them) moves into one
    component-level binding per component, ``resources/<system>.<component>.ssv`` with bare
    variable names: libcosim reads only component-level bindings. The co-simulation annotation is
    kept and its rates are also written as libcosim's (``com.opensimulationplatform``: base step,
    and a step-size hint per component). Inputs that no connection drives are left undeclared, to
    their FMU's start value: fmpy.ssp (0.3.x) wires a declared but unconnected input to the
    previous connection's source.

    Parameters
    ----------
    ssd_path : str or Path
        The system's ``.ssd`` (its FMUs built).
    dest_dir : str or Path
        The folder the archive is written to, as ``<system>.ssp``.
    common_step : float, optional
        One step for every component [s]: the archive then declares Jacobi at that step (what the
        benchmarks and the cross-master tests compare), not the system's rates.

    Notes
    -----
    Other masters (libcosim, fmpy.ssp) exchange by Jacobi; a Gauss-Seidel system, packed at its own
    rates, would lose the oil column's damping there (a Jacobi plant joint at 0.25 ms keeps a
    quarter of it, :mod:`shakefmu.design.coupling`) and the valve command a step (TVC runs away).
    So an archive packed at the system's rates is a Jacobi system (:func:`_to_jacobi`), and
    shakefmu's own annotation says Jacobi too, so that every master runs the archive the same way.
    ``common_step`` archives keep the FMUs' default (no extrapolation): they are for comparing
    masters, at a step where plain Jacobi is stable.

    Returns
    -------
    Path
        The archive (validated against the SSP 1.0 XSDs before it is written).
    """
    import tempfile
    import zipfile
    system = read_ssd(ssd_path)
    root = etree.parse(str(system.path)).getroot()
    if common_step is not None:
        if not (common_step > 0 and math.isfinite(common_step)):
            raise SpecError(f"common step must be > 0 s, got {common_step}")
        system.step, system.algorithm = float(common_step), "jacobi"
        for c in system.components:
            c.decimation = 1
        for cs in root.iterfind("ssd:Annotations/ssc:Annotation/sfm:CoSimulation", NS):
            cs.set("step", repr(system.step))
            cs.set("algorithm", "jacobi")
            for r in cs.findall("sfm:Rate", NS):
                cs.remove(r)
    else:
        jacobi_bindings = _to_jacobi(system, root)
    files = {}  # archive name -> file on disk
    for c in system.components:
        if not c.path.is_file():
            raise SpecError(f"{system.path}: component {c.name}: FMU not found at {c.path} (run 'shakefmu build')")
        name = f"resources/{c.path.name}"
        if files.get(name, c.path) != c.path:
            raise SpecError(f"{system.path}: two different FMUs are both named {c.path.name}")
        files[name] = c.path
    for b in list(root.iter(_q("ssd", "ParameterBindings"))):
        b.getparent().remove(b)
    ends = {con.end for con in system.connections}
    by_comp = {c.name: c for c in system.components}
    params = {c.name: {} for c in system.components}
    for p in system.parameters:  # in binding order: a later value of the same name wins, as in read_ssd
        params[p.component][p.name] = p
    if common_step is None:
        for p in jacobi_bindings:  # the system's own values win
            params[p.component].setdefault(p.name, p)
    step_hint = []
    for ce in root.iter(_q("ssd", "Component")):
        c = by_comp[ce.get("name")]
        ce.set("source", f"resources/{c.path.name}")
        for k in list(ce.iterfind("ssd:Connectors/ssd:Connector", NS)):
            if k.get("kind") == "input" and (c.name, k.get("name")) not in ends:
                k.getparent().remove(k)
        if params[c.name]:
            pb = etree.Element(_q("ssd", "ParameterBindings"))
            etree.SubElement(pb, _q("ssd", "ParameterBinding"), source=f"resources/{system.name}.{c.name}.ssv")
            pos = 1 if ce.find("ssd:Connectors", NS) is not None else 0
            ce.insert(pos, pb)
        step_hint.append((ce, c.decimation * system.step))
    osp = "http://opensimulationplatform.com/SSP/OSPAnnotations"
    for ce, h in step_hint:
        anns = ce.find("ssd:Annotations", NS)
        if anns is None:
            anns = etree.SubElement(ce, _q("ssd", "Annotations"))
        # libcosim matches the literal tag "osp:...": the prefix must be osp
        a = etree.SubElement(anns, _q("ssc", "Annotation"), type="com.opensimulationplatform", nsmap={"osp": osp})
        etree.SubElement(a, etree.QName(osp, "StepSizeHint"), value=repr(h))
    de = root.find("ssd:DefaultExperiment", NS)
    if de is None:
        de = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(system.start_time))
    anns = de.find("ssd:Annotations", NS)
    if anns is None:
        anns = etree.SubElement(de, _q("ssd", "Annotations"))
    a = etree.SubElement(anns, _q("ssc", "Annotation"), type="com.opensimulationplatform", nsmap={"osp": osp})
    alg = etree.SubElement(a, etree.QName(osp, "Algorithm"))
    etree.SubElement(alg, etree.QName(osp, "FixedStepAlgorithm"), baseStepSize=repr(system.step))
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    out = dest / f"{system.name}.ssp"
    tmp = out.with_suffix(".ssp.part")
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        _write(root, work / "SystemStructure.ssd", "SystemStructureDescription.xsd")
        for cname, ps in params.items():
            if ps:
                f = work / f"{system.name}.{cname}.ssv"
                write_ssv(f, f"{system.name}.{cname}", list(ps.values()), component_level=True)
                files[f"resources/{f.name}"] = f
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(work / "SystemStructure.ssd", "SystemStructure.ssd")
            for name, src in sorted(files.items()):
                z.write(src, name)
    os.replace(tmp, out)  # never a half-written archive under the final name
    return out


#: the FMU parameter that extrapolates plant-joint inputs (shakefmu.fmi.runtime.extrapolation_row)
EXTRAPOLATION = "extrapolate_inputs"
#: an archive's base step is the system's step over this: the exchange delay a Jacobi master puts
#: into the control loop (one step) is then a tenth of the 2 kHz control period
JACOBI_REFINE = 5


def _to_jacobi(system, root):
    """Turn a system (and its SSD ``root``) into the Jacobi system an archive holds; return the
    parameter bindings that go with it.

    A Jacobi master passes every output on one step late. The FMUs make up for it with
    ``extrapolate_inputs``: on the plant joint each holds its input at its extrapolation to the
    middle of the step; an actuator holds a command that arrived a step late at u_k + (u_k - u_k-1)
    for one step. The plant joint and the controllers are stepped at the system's step /
    :data:`JACOBI_REFINE`, so that what is left of the command's delay is second order in a short
    step; the controllers sample at their own period (``Ts``) and the platforms draw their sensor
    noise on their own period's grid (``noise_dt``), as in the system: the control law, the noise
    and the plant physics stay the system's.
    """
    base = system.step / JACOBI_REFINE
    binds = []
    for c in system.components:
        names = _parameter_names(c.path)
        period = c.decimation * system.step
        fast = EXTRAPOLATION in names or "Ts" in names
        c.decimation = 1 if fast else c.decimation * JACOBI_REFINE
        if EXTRAPOLATION in names:
            binds.append(Parameter(c.name, EXTRAPOLATION, True, "Boolean", origin="Jacobi archive"))
        for n in ("Ts", "noise_dt"):
            if n in names:
                binds.append(Parameter(c.name, n, period, "Real", "s", origin="Jacobi archive"))
    system.step, system.algorithm = base, "jacobi"
    for cs in root.iterfind("ssd:Annotations/ssc:Annotation/sfm:CoSimulation", NS):
        cs.set("step", repr(base))
        cs.set("algorithm", "jacobi")
        for r in cs.findall("sfm:Rate", NS):
            cs.remove(r)
        for c in system.components:
            if c.decimation != 1:
                etree.SubElement(cs, _q("sfm", "Rate"), component=c.name, decimation=str(c.decimation))
    return binds


def _parameter_names(fmu):
    """Names of the parameters an FMU declares."""
    from fmpy import read_model_description
    try:
        md = read_model_description(str(fmu))
    except Exception as e:
        raise SpecError(f"cannot read the model description of {fmu}: {e}") from None
    return {v.name for v in md.modelVariables if v.causality == "parameter"}


def fmpy_parameter_set(ssp):
    """The parameter sets of an archive from :func:`pack_ssp` as the one ``parameter_set`` that
    ``fmpy.ssp.simulate_ssp`` applies (it reads no binding itself): names prefixed with the
    component, Booleans as 0/1 (fmpy compares them with 0.0), and String values, which fmpy cannot
    set, required to equal the FMU's own start value.

    Parameters
    ----------
    ssp : str or Path
        The archive.

    Returns
    -------
    dict
        ``{"component.variable": value}``.

    Raises
    ------
    SpecError
        If a String parameter differs from the FMU's start value.
    """
    import tempfile
    import zipfile
    from fmpy import read_model_description
    from fmpy.ssp.ssd import ParameterSet, read_ssv
    keep = []
    with zipfile.ZipFile(ssp) as z, tempfile.TemporaryDirectory() as tmp:
        z.extractall(tmp)
        root = etree.fromstring(z.read("SystemStructure.ssd"))
        for c in root.iterfind(".//ssd:Component", NS):
            md = None
            for b in c.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                for p in read_ssv(os.path.join(tmp, b.get("source"))).parameters:
                    if p.type == "Boolean":
                        p.value = 1.0 if str(p.value).lower() in ("true", "1") else 0.0
                    elif p.type == "String":
                        md = md or read_model_description(os.path.join(tmp, c.get("source")))
                        start = {v.name: v.start for v in md.modelVariables}[p.name]
                        if start != p.value:
                            raise SpecError(f"{ssp}: fmpy.ssp cannot set the String parameter "
                                            f"{c.get('name')}.{p.name} ({p.value!r}; the FMU's start "
                                            f"is {start!r})")
                        continue
                    p.name = f"{c.get('name')}.{p.name}"
                    keep.append(p)
    ps = ParameterSet()
    ps.parameters = keep
    return ps
