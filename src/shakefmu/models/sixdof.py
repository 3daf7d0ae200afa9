r"""6-DOF shake table: a rigid platform on eight hydraulic actuators (ADC paper, Table 1).

Frames and coordinates
----------------------
World frame fixed to the base, z up. The task-space coordinates are those of the *control point*
(the centre of the square formed by the horizontal actuators' upper gimbals):
:math:`q = [x, y, z, \phi, \theta, \psi]`, with :math:`R = R_z(\psi) R_y(\theta) R_x(\phi)`.
Velocities and accelerations are the control point's linear ones and the platform's angular ones
in the world frame, :math:`\dot q = [v, \omega]`; for the small rotations of a shake table
:math:`\omega \approx [\dot\phi, \dot\theta, \dot\psi]`.

Kinematics
----------
Actuator :math:`i` joins the lower gimbal :math:`b_i` (world) to the upper gimbal :math:`u_i`
(platform frame): :math:`d_i = p + R u_i - b_i`, length :math:`l_i = |d_i|`, axis
:math:`n_i = d_i / l_i`, and the actuator (piston) displacement is :math:`x_{a,i} = l_i - l_{0,i}`
with :math:`l_{0,i}` the length at the work-ready pose. The Jacobian maps
:math:`\dot l = J \dot q` with rows :math:`[n_i^T, (R u_i \times n_i)^T]`; :math:`J^T` maps
the actuator forces to the wrench at the control point (ADC eqs. 1-2). Forward kinematics solves
:math:`l(q) = l_m` in the least-squares sense by Gauss-Newton (eight lengths, six unknowns).

Dynamics (Newton-Euler about the centre of gravity, gravity included)
----------------------------------------------------------------------
.. math::
    m \ddot p_{cg} = \sum_i F_i n_i + m g, \qquad
    I_w \dot\omega + \omega \times I_w \omega = \sum_i (R u_i - c) \times F_i n_i

with :math:`c = R c_b` the centre of gravity relative to the control point and
:math:`I_w = R I_b R^T`; the control point then follows
:math:`\ddot p = \ddot p_{cg} - \dot\omega\times c - \omega\times(\omega\times c)` (the
centripetal and Coriolis terms of ADC eq. 1). Actuator rod and gimbal masses are neglected.

Default geometry (DESIGN.md section 5, our reading of the paper's d1-d4): four horizontal
actuators in a pinwheel, upper gimbals at (+-0.585, +-0.385, 0) (along X) and (-+0.385, +-0.585, 0)
(along Y), 1.072 m long; four vertical ones at (+-0.3, +-0.3, -0.162), 1.294 m long. The load's
centre of gravity is taken 0.32 m *above* the control point (the paper lists -0.32 m, which with a
z-up frame would put a table-top load under the table).
"""
from dataclasses import dataclass, field
import math

import numpy as np

from ._check import check_all, finite
from .hydraulics import ActuatorParams, EndStop
from ..errors import ConfigurationError

N_ACT = 8
G0 = 9.80665


def _default_geometry():
    h, v = 1.072, 1.294
    up = [(0.585, 0.385, 0.0), (-0.585, -0.385, 0.0), (-0.385, 0.585, 0.0), (0.385, -0.585, 0.0),
          (0.3, 0.3, -0.162), (-0.3, 0.3, -0.162), (-0.3, -0.3, -0.162), (0.3, -0.3, -0.162)]
    # horizontal lower gimbals outboard along the actuator's axis, vertical ones straight below
    lo = [(0.585 + h, 0.385, 0.0), (-0.585 - h, -0.385, 0.0), (-0.385, 0.585 + h, 0.0),
          (0.385, -0.585 - h, 0.0)] + [(x, y, z - v) for x, y, z in up[4:]]
    return up, lo


_UP, _LO = _default_geometry()


@dataclass
class SixDofParams:
    """Rigid 6-DOF platform parameters (defaults: ADC paper Table 1, DESIGN.md section 5).

    Attributes
    ----------
    m_table, m_load : masses [kg]
    I_table, I_load : principal moments of inertia about each body's own centre of gravity [kg.m2]
    c_table, c_load : centres of gravity relative to the control point, platform frame [m]
    ux, uy, uz : upper gimbal coordinates, platform frame, relative to the control point [m] (8 each)
    bx, by, bz : lower gimbal coordinates, world frame [m] (8 each)
    stroke : total actuator stroke [m]; end stops at +-stroke/2 from the work-ready length
    k_stop, c_stop : end-stop contact stiffness [N/m] and damping [N.s/m]
    g : gravitational acceleration [m/s2] (acts along -z)
    h_max : largest internal integration step [s]
    """

    m_table: float = 285.0
    I_table: list = field(default_factory=lambda: [27.0, 27.0, 53.0])
    c_table: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    m_load: float = 145.0
    I_load: list = field(default_factory=lambda: [9.5, 9.5, 6.0])
    c_load: list = field(default_factory=lambda: [-0.1, 0.0, 0.32])
    ux: list = field(default_factory=lambda: [p[0] for p in _UP])
    uy: list = field(default_factory=lambda: [p[1] for p in _UP])
    uz: list = field(default_factory=lambda: [p[2] for p in _UP])
    bx: list = field(default_factory=lambda: [p[0] for p in _LO])
    by: list = field(default_factory=lambda: [p[1] for p in _LO])
    bz: list = field(default_factory=lambda: [p[2] for p in _LO])
    stroke: float = 0.15
    k_stop: float = 1.0e8
    c_stop: float = 2.0e5
    g: float = G0
    h_max: float = 2.5e-4

    def validate(self):
        """Raise :class:`ConfigurationError` naming the first non-physical parameter."""
        owner = "SixDofPlatform"
        check_all(self, owner, positives=("m_table", "stroke", "k_stop", "h_max"),
                  nonnegatives=("m_load", "c_stop", "g"))
        for name in ("I_table", "I_load", "c_table", "c_load", "ux", "uy", "uz", "bx", "by", "bz"):
            vals = getattr(self, name)
            n = 3 if name[0] in "Ic" else N_ACT
            if len(vals) != n:
                raise ConfigurationError(f"{owner}: parameter '{name}' needs {n} values, got {len(vals)}")
            for k, v in enumerate(vals):
                finite(owner, f"{name}[{k + 1}]", v)
        for name in ("I_table", "I_load"):
            vals = getattr(self, name)
            if min(vals) < 0.0 or (name == "I_table" and min(vals) <= 0.0):
                raise ConfigurationError(f"{owner}: parameter '{name}' must be positive moments of inertia, "
                                         f"got {list(vals)}")
            a, b, c = sorted(vals)
            if a + b < c * (1.0 - 1e-9):
                raise ConfigurationError(f"{owner}: parameter '{name}' = {list(vals)} violates the triangle "
                                         "inequality of principal moments (no rigid body has them)")
        geo = Geometry(self)
        if np.min(geo.l0) <= 0.5 * self.stroke:
            raise ConfigurationError(f"{owner}: an actuator is shorter than half its stroke "
                                     f"(work-ready lengths {np.round(geo.l0, 4).tolist()} m)")
        if np.linalg.matrix_rank(geo.jacobian(np.zeros(6)), tol=1e-6) < 6:
            raise ConfigurationError(f"{owner}: the actuator geometry does not constrain all six degrees of "
                                     "freedom (the Jacobian is rank deficient)")
        return self

    # -- rigid body -----------------------------------------------------------------------------
    @property
    def mass(self):
        """Total moving mass [kg]."""
        return self.m_table + self.m_load

    @property
    def cog(self):
        """Centre of gravity of table + load relative to the control point, platform frame [m]."""
        return (self.m_table * np.asarray(self.c_table, float)
                + self.m_load * np.asarray(self.c_load, float)) / self.mass

    @property
    def inertia_cog(self):
        """Inertia tensor of table + load about their common centre of gravity, platform frame [kg.m2]."""
        c = self.cog
        out = np.zeros((3, 3))
        for m, I, ci in ((self.m_table, self.I_table, self.c_table), (self.m_load, self.I_load, self.c_load)):
            d = np.asarray(ci, float) - c
            out += np.diag(np.asarray(I, float)) + m * (d @ d * np.eye(3) - np.outer(d, d))
        return out

    def task_inertia(self):
        """Generalized inertia M_t at the control point (ADC eq. 1) for [a, omega_dot] [kg, kg.m, kg.m2]."""
        m, c = self.mass, self.cog
        C = skew(c)
        M = np.zeros((6, 6))
        M[:3, :3] = m * np.eye(3)
        M[:3, 3:] = -m * C
        M[3:, :3] = m * C
        M[3:, 3:] = self.inertia_cog - m * C @ C
        return M


def skew(v):
    """Cross-product matrix: skew(a) @ b == a x b."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a, b):
    """a x b along the last axis (broadcasting); numpy.cross costs five times more on these sizes."""
    if a.ndim == 1 and b.ndim == 1:  # two 3-vectors: scalar arithmetic, no array temporaries
        x0, x1, x2 = a.tolist()
        y0, y1, y2 = b.tolist()
        return np.array((x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    # the shape of the result without numpy.broadcast_shapes (pure Python, a third of this call)
    shape = a.shape if (a.shape == b.shape or b.ndim == 1) else (b.shape if a.ndim == 1 else
                                                                np.broadcast_shapes(a.shape, b.shape))
    out = np.empty(shape)
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def rotation(eta):
    """R = Rz(psi) Ry(theta) Rx(phi) for eta = (phi, theta, psi) [rad]."""
    cf, sf = math.cos(eta[0]), math.sin(eta[0])
    ct, st = math.cos(eta[1]), math.sin(eta[1])
    cp, sp = math.cos(eta[2]), math.sin(eta[2])
    return np.array([[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                     [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                     [-st, ct * sf, ct * cf]])


def euler_rate_matrix(eta):
    """E with omega (world) = E @ [phi_dot, theta_dot, psi_dot] for the Z-Y-X angles."""
    ct, st = math.cos(eta[1]), math.sin(eta[1])
    cp, sp = math.cos(eta[2]), math.sin(eta[2])
    return np.array([[cp * ct, -sp, 0.0], [sp * ct, cp, 0.0], [-st, 0.0, 1.0]])


class Geometry:
    """Actuator kinematics of a :class:`SixDofParams` parameter set."""

    def __init__(self, p):
        self.U = np.column_stack([p.ux, p.uy, p.uz]).astype(float)  # (8, 3) platform frame
        self.B = np.column_stack([p.bx, p.by, p.bz]).astype(float)  # (8, 3) world
        self.l0 = np.linalg.norm(self.U - self.B, axis=1)

    def legs(self, q):
        """(r, d, l): upper gimbals relative to the control point (world), leg vectors, lengths."""
        r = self.U @ rotation(q[3:6]).T
        d = np.asarray(q[:3], float) + r - self.B
        return r, d, np.sqrt(np.einsum("ij,ij->i", d, d))

    def lengths(self, q):
        """Actuator lengths [m] at pose q."""
        return self.legs(q)[2]

    def jacobian(self, q):
        """J (8x6) with l_dot = J [v, omega] at pose q; J^T maps actuator forces to the wrench."""
        r, d, l = self.legs(q)
        n = d / l[:, None]
        return np.hstack([n, cross(r, n)])

    def forward(self, lengths, q0=None, iters=8, tol=1e-12):
        """Pose q from actuator lengths [m] by Gauss-Newton, starting at ``q0`` (default: work-ready).

        Raises
        ------
        ConfigurationError
            If the lengths are not reachable (the iteration does not converge).
        """
        q = np.zeros(6) if q0 is None else np.array(q0, float)
        lm = np.asarray(lengths, float)
        for _ in range(iters):
            r, d, l = self.legs(q)
            n = d / l[:, None]
            Jq = np.hstack([n, cross(r, n) @ euler_rate_matrix(q[3:6])])
            dq = np.linalg.lstsq(Jq, lm - l, rcond=None)[0]
            q += dq
            if float(dq @ dq) < tol * tol:
                return q
        if float(dq @ dq) > 1e-12:
            raise ConfigurationError(f"forward kinematics did not converge for lengths {np.round(lm, 5).tolist()} m")
        return q


def actuator_params(**overrides):
    """The 6-DOF table's actuators (ADC paper Table 1; the rest typical hardware, documented here).

    Piston/rod 63/45 mm (annulus A = 1.527e-3 m2), stroke 0.15 m, 100 bar supply, valve rated
    30 L/min at 210 bar, second order 120 Hz / 0.7 ("> 100 Hz"). Assumed: return 3 bar, 30 mm dead
    length per chamber, bulk modulus 0.7 GPa, and a leakage of 2e-11 m3/(s.Pa) that lumps the
    piston leakage with the valve's flow-pressure coefficient near null: the oil-column modes
    (46-72 Hz) get 19-30 % damping, the textbook range for a servo actuator, and holding the static
    load costs about 0.4 V of valve command (the load pressure decays in 6 ms with the valve shut).
    """
    vals = dict(A=math.pi / 4.0 * (0.063 ** 2 - 0.045 ** 2), stroke=0.15, dead_length=0.03, beta=0.7e9,
                Ps=10.0e6, Pr=0.3e6, Cl=2.0e-11, Q_rated=30.0 / 60000.0, dp_rated=21.0e6, u_max=10.0,
                valve_order=2, f_v=120.0, zeta_v=0.7)
    vals.update(overrides)
    return ActuatorParams(**vals)


class SixDofPlatform:
    """Rigid platform on eight actuators, integrated with the actuator forces held over each step.

    Heun's method (exact for a constant acceleration, which the held forces nearly give) with
    substeps of at most ``h_max``; the end stops act along each actuator's axis.

    Parameters
    ----------
    params : SixDofParams
    """

    def __init__(self, params=None):
        self.p = (params or SixDofParams()).validate()
        p = self.p
        self.geo = Geometry(p)
        self.m = p.mass
        self.cb = p.cog
        self.Ib = p.inertia_cog
        self.gvec = np.array([0.0, 0.0, -p.g])
        self.stop = EndStop(0.5 * p.stroke, p.k_stop, p.c_stop)
        self.reset()

    def reset(self):
        """At rest in the work-ready pose."""
        self.x = np.zeros(12)  # p, eta, v, omega
        self.stop_hits = 0
        self._in_contact = False
        self.stop_force = 0.0
        self._cache_key = None
        self._kin_cache = None

    def get_state(self):
        return {"x": self.x.tolist(), "hits": self.stop_hits, "contact": self._in_contact}

    def set_state(self, s):
        self.x = np.array(s["x"], float)
        self.stop_hits = int(s["hits"])
        self._in_contact = bool(s["contact"])
        self._cache_key = None
        self._kin_cache = None

    def is_finite(self):
        return bool(np.all(np.isfinite(self.x)))

    # -- dynamics -------------------------------------------------------------------------------
    def _kin(self, x):
        """Actuator kinematics and end-stop forces for the state ``x`` (no force input needed)."""
        geo = self.geo
        eta, v, w = x[3:6], x[6:9], x[9:12]
        R = rotation(eta)
        r = geo.U @ R.T
        d = x[:3] + r - geo.B
        l = np.sqrt(np.einsum("ij,ij->i", d, d))
        n = d / l[:, None]
        vu = v + cross(w, r)
        ldot = np.einsum("ij,ij->i", n, vu)
        xa = l - geo.l0
        stop = self.stop
        contact = np.abs(xa) > stop.half_stroke
        fstop = np.zeros(xa.size)
        if contact.any():
            for i in np.nonzero(contact)[0]:
                fstop[i] = stop.force(xa[i], ldot[i])
        return R, r, n, l, vu, ldot, xa, contact, fstop

    def _eval(self, x, F, kin=None):
        """Derivative of the state and the kinematic quantities for actuator forces F [N]."""
        R, r, n, l, vu, ldot, xa, contact, fstop = kin or self._kin(x)
        eta, v, w = x[3:6], x[6:9], x[9:12]
        f = (np.asarray(F, float) + fstop)[:, None] * n
        c = R @ self.cb
        Iw = R @ self.Ib @ R.T
        tau = cross(r - c, f).sum(axis=0)
        wd = np.linalg.solve(Iw, tau - cross(w, Iw @ w))
        a_cg = f.sum(axis=0) / self.m + self.gvec
        a = a_cg - cross(wd, c) - cross(w, cross(w, c))
        etad = np.linalg.solve(euler_rate_matrix(eta), w)
        dx = np.concatenate([v, etad, a, wd])
        return dx, (r, n, l, vu, ldot, xa, contact, fstop)

    def step(self, h, F):
        """Advance by ``h`` [s] with the actuator forces ``F`` (8) [N] held."""
        nsub = max(1, int(math.ceil(h / self.p.h_max - 1e-9)))
        dt = h / nsub
        for _ in range(nsub):
            k1, kin = self._eval(self.x, F, self.kinematics() if _ == 0 else None)
            k2, _k = self._eval(self.x + dt * k1, F)
            self.x = self.x + 0.5 * dt * (k1 + k2)
            self._kin_cache = None
        contact = kin[6]
        if contact.any() and not self._in_contact:
            self.stop_hits += 1
        self._in_contact = bool(contact.any())
        self._cache_key = None

    def kinematics(self):
        """The state-only quantities, cached until the state changes: (R, r, n, l, vu, ldot, xa,
        contact, fstop) -- rotation, rod-end offsets, axes, lengths [m], rod-end velocities, actuator
        velocities [m/s], displacements [m], contact flags, end-stop forces [N]."""
        if self._kin_cache is None:
            self._kin_cache = self._kin(self.x)
        return self._kin_cache

    def outputs(self, F):
        """Kinematics and accelerations now, for the actuator forces ``F`` [N] (cached per state and F).

        Returns
        -------
        dict
            q (6) [m, rad], qd (6) [m/s, rad/s] (control point velocity, angular velocity),
            qdd (6) [m/s2, rad/s2], xa, va, aa (8 each) actuator displacement [m], velocity [m/s],
            acceleration [m/s2], F_stop (8) end-stop forces [N].
        """
        key = tuple(F)
        if self._cache_key == key:
            return self._cache
        dx, (r, n, l, vu, ldot, xa, contact, fstop) = self._eval(self.x, F, self.kinematics())
        a, wd, w = dx[6:9], dx[9:12], self.x[9:12]
        au = a + cross(wd, r) + cross(w, cross(w, r))
        # l_ddot = n . a_u + (|v_u|^2 - l_dot^2) / l
        aa = np.einsum("ij,ij->i", n, au) + (np.einsum("ij,ij->i", vu, vu) - ldot ** 2) / l
        self._cache = {"q": self.x[:6].copy(), "qd": self.x[6:12].copy(), "qdd": np.concatenate([a, wd]),
                       "xa": xa, "va": ldot, "aa": aa, "F_stop": fstop}
        self._cache_key = key
        self.stop_force = float(np.max(np.abs(fstop)))
        return self._cache

    def static_forces(self):
        """Actuator forces [N] that hold the platform at rest in the work-ready pose (least-norm)."""
        J = self.geo.jacobian(np.zeros(6))
        w = np.zeros(6)
        w[:3] = self.m * self.gvec
        w[3:] = cross(self.cb, self.m * self.gvec)
        return -np.linalg.lstsq(J.T, w, rcond=None)[0]


__all__ = ["actuator_params", "SixDofParams", "SixDofPlatform", "Geometry", "rotation", "euler_rate_matrix", "skew",
           "N_ACT", "G0"]
