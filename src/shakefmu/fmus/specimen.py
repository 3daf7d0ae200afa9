"""Specimen FMU: linear shear building on the table, returns its base shear."""
from pythonfmu import DefaultExperiment

from shakefmu.errors import ConfigurationError
from shakefmu.fmi.runtime import ShakeSlave, Var, array, extrapolation_row
from shakefmu.models.specimen import MAX_STOREYS, ShearBuilding, SpecimenParams

_D = SpecimenParams()
_pad = lambda xs: list(xs) + [xs[-1]] * (MAX_STOREYS - len(xs))


class Specimen(ShakeSlave):
    """1..5-storey shear building driven by the table acceleration (Nakata eq. 7)."""

    author = "shakefmu"
    description = "Linear shear-building specimen; table acceleration in, base shear out"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-4)
    EXTRAPOLATED = ("at",)

    VARIABLES = (
        [Var("n_storeys", "parameter", "", "number of storeys used (1..5)", 1, "Integer")]
        + array("m", MAX_STOREYS, "parameter", "kg", "storey mass", _pad(_D.m))
        + array("k", MAX_STOREYS, "parameter", "N/m", "storey stiffness", _pad(_D.k))
        + array("c", MAX_STOREYS, "parameter", "N.s/m", "storey damping", _pad(_D.c))
        + [extrapolation_row()]
        + [Var("at", "input", "m/s2", "table acceleration", 0.0),
           Var("Fs", "output", "N", "base shear of the specimen on the table", attr="o_fs"),
           Var("d_top", "output", "m", "top storey displacement relative to the table", attr="o_dtop")]
    )

    def setup(self):
        n = int(self.n_storeys)
        if not 1 <= n <= MAX_STOREYS:
            raise ConfigurationError(f"Specimen: parameter 'n_storeys' must be 1..{MAX_STOREYS}, got {n}")
        self.model = ShearBuilding(SpecimenParams(m=self.m[:n], k=self.k[:n], c=self.c[:n]))

    o_fs = property(lambda self: self.model.base_shear if self._ready else 0.0)
    o_dtop = property(lambda self: float(self.model.x[self.model.n - 1]) if self._ready else 0.0)

    def step(self, t, h):
        self.model.step(h, self.at)
