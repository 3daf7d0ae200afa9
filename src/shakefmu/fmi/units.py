"""SI units used by shakefmu variables, as FMI/SSP base-unit exponents."""
from ..errors import SpecError

#: unit name -> SI base-unit exponents (kg, m, s, A, K, mol, cd, rad)
UNITS = {
    "1": {},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m2": {"m": 2},
    "m3": {"m": 3},
    "m3/s": {"m": 3, "s": -1},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "V2": {"kg": 2, "m": 4, "s": -6, "A": -2},
    "V/m": {"kg": 1, "m": 1, "s": -3, "A": -1},
    "V/(m.s)": {"kg": 1, "m": 1, "s": -4, "A": -1},
    "V.s/m": {"kg": 1, "m": 1, "s": -2, "A": -1},
    "m3/(s.Pa)": {"kg": -1, "m": 4, "s": 1},
    "m3/(s.V)": {"kg": -1, "m": 1, "s": 2, "A": 1},
    "s2": {"s": 2},
    "1/s": {"s": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "V/rad": {"kg": 1, "m": 2, "s": -3, "A": -1, "rad": -1},
}


def base_unit(name):
    """Exponents of ``name``; raises :class:`SpecError` for an unknown unit."""
    try:
        return UNITS[name]
    except KeyError:
        raise SpecError(f"unknown unit {name!r} (known: {', '.join(sorted(UNITS))})") from None


def literal(value, typ):
    """``value`` of FMI/SSP type ``typ`` as the text both a modelDescription start value and an SSV
    parameter carry (one format, so the two read back the same): ``true``/``false``, the shortest
    repr of a Real that round-trips, or ``str``.

    Parameters
    ----------
    value : bool, int, float or str
        The value.
    typ : str
        ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"String"``.

    Returns
    -------
    str
    """
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Real":
        return repr(float(value))
    return str(value)
