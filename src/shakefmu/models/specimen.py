r"""Linear shear-building specimen on the table (control-structure interaction, Nakata eq. 7).

Storey displacements :math:`u` relative to the table, driven by the absolute table acceleration
:math:`a_t`:

.. math:: M\ddot u + C\dot u + K u = -M\,\mathbf 1\, a_t, \qquad F_s = k_1 u_1 + c_1 \dot u_1

:math:`F_s` is the base shear the specimen exerts on the table. The model is linear, so each step
is the exact zero-order-hold discretization (matrix exponential, cached per step size).
"""
from dataclasses import dataclass, field
import math

import numpy as np

from .checks import positive, nonnegative
from ..errors import ConfigurationError

MAX_STOREYS = 5


@dataclass
class SpecimenParams:
    """Shear building: per storey mass m [kg], stiffness k [N/m], damping c [N.s/m]."""

    m: list = field(default_factory=lambda: [250.0])
    k: list = field(default_factory=lambda: [250.0 * (2 * math.pi * 3.0) ** 2])
    c: list = field(default_factory=lambda: [2 * 0.02 * math.sqrt(250.0 * 250.0 * (2 * math.pi * 3.0) ** 2)])

    def validate(self):
        n = len(self.m)
        if not (1 <= n <= MAX_STOREYS) or len(self.k) != n or len(self.c) != n:
            raise ConfigurationError(
                f"Specimen: need 1..{MAX_STOREYS} storeys with one m, k and c each "
                f"(got {len(self.m)}, {len(self.k)}, {len(self.c)})")
        for i in range(n):
            positive("Specimen", f"m[{i + 1}]", self.m[i])
            positive("Specimen", f"k[{i + 1}]", self.k[i])
            nonnegative("Specimen", f"c[{i + 1}]", self.c[i])
        return self

    @classmethod
    def single(cls, mass, freq, zeta):
        """One storey of ``mass`` [kg] with fixed-base frequency ``freq`` [Hz] and ratio ``zeta``."""
        k = mass * (2 * math.pi * freq) ** 2
        return cls(m=[mass], k=[k], c=[2 * zeta * math.sqrt(k * mass)])


class ShearBuilding:
    """n-storey linear shear building with exact ZOH stepping."""

    def __init__(self, params=None):
        self.p = (params or SpecimenParams()).validate()
        n = len(self.p.m)
        self.n = n
        M = np.diag(np.asarray(self.p.m, float))
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        k = np.asarray(self.p.k, float)
        c = np.asarray(self.p.c, float)
        for i in range(n):
            K[i, i] += k[i]
            C[i, i] += c[i]
            if i + 1 < n:
                K[i, i] += k[i + 1]
                C[i, i] += c[i + 1]
                K[i, i + 1] = K[i + 1, i] = -k[i + 1]
                C[i, i + 1] = C[i + 1, i] = -c[i + 1]
        Minv = np.linalg.inv(M)
        self.Ac = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
        self.Bc = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
        self.k1, self.c1 = k[0], c[0]
        self._h = None
        self.x = np.zeros(2 * n)

    def reset(self):
        self.x = np.zeros(2 * self.n)

    def get_state(self):
        return self.x.tolist()

    def set_state(self, s):
        self.x = np.asarray(s, float).copy()

    def is_finite(self):
        return math.isfinite(sum(self.x.tolist()))  # (see HydraulicActuator.is_finite)

    @property
    def base_shear(self):
        """Force of the specimen on the table [N]."""
        return float(self.k1 * self.x[0] + self.c1 * self.x[self.n])

    def step(self, h, at):
        """Advance by ``h`` [s] with table acceleration ``at`` [m/s2] held."""
        if self._h != h:
            m = 2 * self.n
            Mx = np.zeros((m + 1, m + 1))
            Mx[:m, :m] = self.Ac
            Mx[:m, m:] = self.Bc
            from scipy.linalg import expm  # at the first step only: keep scipy out of start-up
            E = expm(Mx * h)
            self._Ad, self._Bd = E[:m, :m], E[:m, m]
            self._h = h
        self.x = self._Ad @ self.x + self._Bd * at
