"""The one exception hierarchy of shakefmu.

Every error a user can cause (bad file, bad parameter, bad connection, a run that fails) is a
:class:`ShakefmuError`; the CLI turns it into a one-line message and a non-zero exit code.  The
classes also derive from the matching built-in so callers may catch ``ValueError`` as usual.

This module has no dependencies: it is bundled into every FMU.
"""


class ShakefmuError(Exception):
    """Base class of every error raised by shakefmu."""


class ConfigurationError(ShakefmuError, ValueError):
    """A parameter is missing, non-finite or non-physical (e.g. a mass <= 0)."""


class RecordError(ShakefmuError, ValueError):
    """A ground-motion record file is unreadable, corrupt or inconsistent."""


class SpecError(ShakefmuError, ValueError):
    """A system specification (SSD/SSV) is malformed or inconsistent."""


class ConnectionCheckError(SpecError):
    """A connection joins variables that do not fit (causality, type or unit)."""


class FMUError(ShakefmuError, RuntimeError):
    """An FMU could not be loaded, built or validated."""


class SimulationError(ShakefmuError, RuntimeError):
    """A co-simulation run failed (an FMU error, divergence, a stroke limit hit hard).

    Attributes
    ----------
    component : str or None
        Name of the component that failed.
    time : float or None
        Simulation time of the failure [s].
    """

    def __init__(self, message, component=None, time=None):
        super().__init__(message)
        self.component = component
        self.time = time


class Interrupted(SimulationError):
    """A run stopped by Ctrl-C or SIGTERM (what was computed is kept, marked incomplete). A batch of
    runs stops at it, where it would go on past a run that failed.

    Attributes
    ----------
    sigterm : bool
        Stopped by SIGTERM (else by Ctrl-C).
    """

    def __init__(self, message, component=None, time=None, sigterm=False):
        super().__init__(message, component, time)
        self.sigterm = bool(sigterm)

    def __reduce__(self):  # across worker processes, with its attributes
        return (type(self), (str(self), self.component, self.time, self.sigterm))


class LimitError(ConfigurationError):
    """A reference motion exceeds the table's stroke, velocity or force limits."""


def not_found(what, given, known, kind):
    """The message for a name that is neither a file nor one of ``known``: the closest names, and all.

    Parameters
    ----------
    what : str
        What was looked for ("record", "system").
    given : str
        The name or path as given.
    known : sequence of str
        The names that exist.
    kind : str
        What a file of it is (".ssd file", "file").
    """
    import difflib
    key = str(given).rsplit("/", 1)[-1]
    close = difflib.get_close_matches(key, list(known), n=3, cutoff=0.5)
    hint = f"; did you mean {' or '.join(close)}?" if close else ""
    return (f"{what} {str(given)!r}: no such {kind}, and no shipped {what} of that name{hint} "
            f"(shipped: {', '.join(known) or 'none'})")
