"""Parameter checks shared by the models (clear messages that name the parameter)."""
import math

from ..errors import ConfigurationError


def finite(owner, name, value):
    """Return ``float(value)`` or raise if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{owner}: parameter '{name}' must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ConfigurationError(f"{owner}: parameter '{name}' must be finite, got {v}")
    return v


def positive(owner, name, value, unit=""):
    v = finite(owner, name, value)
    if v <= 0.0:
        raise ConfigurationError(f"{owner}: parameter '{name}' must be > 0{' ' + unit if unit else ''}, got {v}")
    return v


def nonnegative(owner, name, value, unit=""):
    v = finite(owner, name, value)
    if v < 0.0:
        raise ConfigurationError(f"{owner}: parameter '{name}' must be >= 0{' ' + unit if unit else ''}, got {v}")
    return v


def check_all(obj, owner, positives=(), nonnegatives=(), finites=()):
    """Check the named attributes of a parameter dataclass."""
    for n in positives:
        positive(owner, n, getattr(obj, n))
    for n in nonnegatives:
        nonnegative(owner, n, getattr(obj, n))
    for n in finites:
        finite(owner, n, getattr(obj, n))
