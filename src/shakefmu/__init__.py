"""shakefmu: servo-hydraulic shake tables as FMI 2.0 co-simulation components."""
from .version import __version__  # noqa: F401

from .errors import (ShakefmuError, ConfigurationError, RecordError, SpecError,  # noqa: F401
                     ConnectionCheckError, FMUError, SimulationError, LimitError)
from .api import SimulationResult, execution, records, simulate, systems  # noqa: F401,E402  (the Python API)
