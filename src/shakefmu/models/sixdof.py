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

Default geometry (docs/design.md section 5, our reading of the paper's d1-d4): four horizontal
actuators in a pinwheel, upper gimbals at (+-0.585, +-0.385, 0) (along X) and (-+0.385, +-0.585, 0)
(along Y), 1.072 m long; four vertical ones at (+-0.3, +-0.3, -0.162), 1.294 m long. The load's
centre of gravity is taken 0.32 m *above* the control point (the paper lists -0.32 m, which with a
z-up frame would put a table-top load under the table).
"""
from dataclasses import dataclass, field
import math

import numpy as np

from .checks import check_all, finite
from .jit import array_property, c_entry, compiled, constants, kernel
from .hydraulics import ActuatorParams, EndStop, count_hit, end_stop_force
from .sensors import BLOCK, draw_noise, noise_slots
from ..errors import ConfigurationError

N_ACT = 8
G0 = 9.80665
#: the six degrees of freedom: the keys of variable names (a_x, q_rz ...) and the labels people read
DOFS = ("x", "y", "z", "rx", "ry", "rz")
LABELS = ("X", "Y", "Z", "Rx", "Ry", "Rz")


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
    """Rigid 6-DOF platform parameters (defaults: ADC paper Table 1, docs/design.md section 5).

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
        self._fk = None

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
        if self._fk is None:
            self._fk = compiled(forward_kinematics)
            self._k = geometry_constants(self.U, self.B, self.l0)
        q = np.zeros(6) if q0 is None else np.array(q0, float)
        lm = np.ascontiguousarray(lengths, float)
        step2 = self._fk(lm, q, self._k, int(iters), float(tol))
        if step2 > 1e-12:
            raise ConfigurationError(f"forward kinematics did not converge for lengths {np.round(lm, 5).tolist()} m")
        return q


def static_forces(p):
    """Actuator forces [N] that hold the platform of the :class:`SixDofParams` ``p`` at rest in the
    work-ready pose (least-norm); needs no kernel, so an FMU can take its start values from it when
    its module is imported."""
    J = Geometry(p).jacobian(np.zeros(6))
    m, g = p.mass, np.array([0.0, 0.0, -p.g])
    w = np.zeros(6)
    w[:3] = m * g
    w[3:] = cross(p.cog, m * g)
    f = -np.linalg.lstsq(J.T, w, rcond=None)[0]
    # where the exact force is zero (the horizontals, by symmetry) least squares leaves round-off,
    # 1e-15 N against 1e3 N, whose digits vary with the LAPACK build: make it the zero it is
    f[np.abs(f) < 1e-12 * np.max(np.abs(f))] = 0.0
    return f


def geometry_constants(U, B, l0, extra=()):
    """The constants of the 6-DOF kernels: U (24), B (24), l0 (8), then ``extra``; an array for the
    compiled kernels, a tuple of floats for the uncompiled ones."""
    return constants(np.concatenate([np.ravel(U), np.ravel(B), np.ravel(l0), np.asarray(extra, float)]))


@kernel()
def _rotation_into(e0, e1, e2, R):
    """R (9, row-major) = Rz(e2) Ry(e1) Rx(e0)."""
    cf, sf = math.cos(e0), math.sin(e0)
    ct, st = math.cos(e1), math.sin(e1)
    cp, sp = math.cos(e2), math.sin(e2)
    R[0] = cp * ct
    R[1] = cp * st * sf - sp * cf
    R[2] = cp * st * cf + sp * sf
    R[3] = sp * ct
    R[4] = sp * st * sf + cp * cf
    R[5] = sp * st * cf - cp * sf
    R[6] = -st
    R[7] = ct * sf
    R[8] = ct * cf


@kernel()
def _leg(x, k, R, i):
    """Leg ``i`` at the pose x[0:3] with the rotation R (9): rod-end offset r = R u_i (world), axis n
    and length l of d = p + r - b_i, as (r0, r1, r2, n0, n1, n2, l)."""
    u0, u1, u2 = k[3 * i], k[3 * i + 1], k[3 * i + 2]
    r0 = R[0] * u0 + R[1] * u1 + R[2] * u2
    r1 = R[3] * u0 + R[4] * u1 + R[5] * u2
    r2 = R[6] * u0 + R[7] * u1 + R[8] * u2
    d0 = x[0] + r0 - k[24 + 3 * i]
    d1 = x[1] + r1 - k[25 + 3 * i]
    d2 = x[2] + r2 - k[26 + 3 * i]
    li = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return r0, r1, r2, d0 / li, d1 / li, d2 / li, li


@kernel()
def _solve(A, b, x):
    """x = A^-1 b for the n x n row-major ``A``, n the size of ``b`` (Gaussian elimination, partial
    pivoting); A, b are overwritten. Returns False if A is singular. (n is not an argument: numba
    compiles a kernel again for each constant it is called with.)"""
    n = b.size
    for c in range(n):
        p = c
        for i in range(c + 1, n):
            if abs(A[i * n + c]) > abs(A[p * n + c]):
                p = i
        if A[p * n + c] == 0.0:
            return False
        if p != c:
            for j in range(n):
                A[c * n + j], A[p * n + j] = A[p * n + j], A[c * n + j]
            b[c], b[p] = b[p], b[c]
        for i in range(c + 1, n):
            f = A[i * n + c] / A[c * n + c]
            for j in range(c, n):
                A[i * n + j] -= f * A[c * n + j]
            b[i] -= f * b[c]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i * n + j] * x[j]
        x[i] = acc / A[i * n + i]
    return True


def _forward_example():
    g = Geometry(SixDofParams())
    return g.l0.copy(), np.zeros(6), geometry_constants(g.U, g.B, g.l0), 3, 1e-12


@kernel(example=_forward_example)
def forward_kinematics(lm, q, k, iters, tol):
    """Gauss-Newton on l(q) = lm (eight lengths, six unknowns) from ``q`` (updated in place), with the
    normal equations of Jq = [n, (R u x n) E(eta)]; ``k`` from :func:`geometry_constants`. Returns the
    squared norm of the last correction."""
    R = np.empty(9)
    Jq = np.empty(48)
    res = np.empty(8)
    N = np.empty(36)
    rhs = np.empty(6)
    dq = np.zeros(6)
    d2 = 0.0
    for _ in range(iters):
        _rotation_into(q[3], q[4], q[5], R)
        ct, st = math.cos(q[4]), math.sin(q[4])
        cp, sp = math.cos(q[5]), math.sin(q[5])
        for i in range(8):
            r0, r1, r2, n0, n1, n2, li = _leg(q, k, R, i)
            c0, c1, c2 = r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0
            # (r x n) E with E = [[cp ct, -sp, 0], [sp ct, cp, 0], [-st, 0, 1]]
            Jq[6 * i] = n0
            Jq[6 * i + 1] = n1
            Jq[6 * i + 2] = n2
            Jq[6 * i + 3] = c0 * cp * ct + c1 * sp * ct - c2 * st
            Jq[6 * i + 4] = -c0 * sp + c1 * cp
            Jq[6 * i + 5] = c2
            res[i] = lm[i] - li
        for a in range(6):
            acc = 0.0
            for i in range(8):
                acc += Jq[6 * i + a] * res[i]
            rhs[a] = acc
            for b in range(6):
                acc = 0.0
                for i in range(8):
                    acc += Jq[6 * i + a] * Jq[6 * i + b]
                N[6 * a + b] = acc
        if not _solve(N, rhs, dq):
            return 1.0e300
        d2 = 0.0
        for a in range(6):
            q[a] += dq[a]
            d2 += dq[a] * dq[a]
        if d2 < tol * tol:
            return d2
    return d2


#: the 6-DOF platform's work array: R at 0, r 9, n 33, l 57, vu 65, actuator velocities 89,
#: displacements 97, end-stop forces 105 (:func:`_legs`), then two derivatives and a trial state at
#: 113, 125, 137 (:func:`sixdof_step`); the kernels index it by these offsets
_W_LD, _W_XA, _W_SIZE = 89, 97, 149


@kernel()
def _legs(x, k, w):
    """Leg kinematics and end-stop forces at the state ``x`` into the work array ``w``: R (9),
    rod-end offsets r (24), axes n (24), lengths l (8), rod-end velocities vu (24), actuator
    velocities (8), displacements (8), end-stop forces (8). Returns the number of legs in contact."""
    _rotation_into(x[3], x[4], x[5], w[0:9])
    half, kst, cst = k[70], k[71], k[72]
    nc = 0
    R = w[0:9]
    for i in range(8):
        r0, r1, r2, n0, n1, n2, li = _leg(x, k, R, i)
        vu0 = x[6] + (x[10] * r2 - x[11] * r1)
        vu1 = x[7] + (x[11] * r0 - x[9] * r2)
        vu2 = x[8] + (x[9] * r1 - x[10] * r0)
        ld = n0 * vu0 + n1 * vu1 + n2 * vu2
        xa = li - k[48 + i]
        j = 3 * i
        w[9 + j], w[10 + j], w[11 + j] = r0, r1, r2
        w[33 + j], w[34 + j], w[35 + j] = n0, n1, n2
        w[57 + i] = li
        w[65 + j], w[66 + j], w[67 + j] = vu0, vu1, vu2
        w[89 + i] = ld
        w[97 + i] = xa
        if abs(xa) > half:
            nc += 1
            w[105 + i] = end_stop_force(xa, ld, half, kst, cst)
        else:
            w[105 + i] = 0.0
    return nc


@kernel()
def _dynamics(x, F, k, w, dx):
    """Newton-Euler: the state derivative ``dx`` (12) for actuator forces F (8) [N], with the leg
    kinematics of ``x`` already in ``w`` (:func:`_legs`). ``k``: ..., cb (3) at 56, Ib (9) at 59,
    m at 68, g at 69."""
    R = w[0:9]
    m, g = k[68], k[69]
    cb0, cb1, cb2 = k[56], k[57], k[58]
    c0 = R[0] * cb0 + R[1] * cb1 + R[2] * cb2
    c1 = R[3] * cb0 + R[4] * cb1 + R[5] * cb2
    c2 = R[6] * cb0 + R[7] * cb1 + R[8] * cb2
    # Iw = R Ib R^T
    Iw = np.empty(9)
    T = np.empty(9)
    for a in range(3):
        for b in range(3):
            T[3 * a + b] = R[3 * a] * k[59 + b] + R[3 * a + 1] * k[62 + b] + R[3 * a + 2] * k[65 + b]
    for a in range(3):
        for b in range(3):
            Iw[3 * a + b] = T[3 * a] * R[3 * b] + T[3 * a + 1] * R[3 * b + 1] + T[3 * a + 2] * R[3 * b + 2]
    fs0 = fs1 = fs2 = 0.0
    t0 = t1 = t2 = 0.0
    for i in range(8):
        j = 3 * i
        fi = F[i] + w[105 + i]
        f0, f1, f2 = fi * w[33 + j], fi * w[34 + j], fi * w[35 + j]
        fs0 += f0
        fs1 += f1
        fs2 += f2
        a0, a1, a2 = w[9 + j] - c0, w[10 + j] - c1, w[11 + j] - c2
        t0 += a1 * f2 - a2 * f1
        t1 += a2 * f0 - a0 * f2
        t2 += a0 * f1 - a1 * f0
    w0, w1, w2 = x[9], x[10], x[11]
    h0 = Iw[0] * w0 + Iw[1] * w1 + Iw[2] * w2
    h1 = Iw[3] * w0 + Iw[4] * w1 + Iw[5] * w2
    h2 = Iw[6] * w0 + Iw[7] * w1 + Iw[8] * w2
    rhs = np.empty(3)
    rhs[0] = t0 - (w1 * h2 - w2 * h1)
    rhs[1] = t1 - (w2 * h0 - w0 * h2)
    rhs[2] = t2 - (w0 * h1 - w1 * h0)
    wd = np.empty(3)
    _solve(Iw, rhs, wd)
    # a = a_cg - wd x c - w x (w x c)
    wc0, wc1, wc2 = w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0
    dx[6] = fs0 / m - (wd[1] * c2 - wd[2] * c1) - (w1 * wc2 - w2 * wc1)
    dx[7] = fs1 / m - (wd[2] * c0 - wd[0] * c2) - (w2 * wc0 - w0 * wc2)
    dx[8] = fs2 / m - g - (wd[0] * c1 - wd[1] * c0) - (w0 * wc1 - w1 * wc0)
    dx[9], dx[10], dx[11] = wd[0], wd[1], wd[2]
    dx[0], dx[1], dx[2] = x[6], x[7], x[8]
    # Euler angle rates: the inverse of E(eta) in closed form
    ct, st = math.cos(x[4]), math.sin(x[4])
    cp, sp = math.cos(x[5]), math.sin(x[5])
    phid = (cp * w0 + sp * w1) / ct
    dx[3] = phid
    dx[4] = -sp * w0 + cp * w1
    dx[5] = w2 + st * phid


def _step_example():
    p = SixDofPlatform()
    return 2.5e-4, 1, p.x, p.static_forces(), p._k, p._w


@kernel(example=_step_example)
def sixdof_step(h, nsub, x, F, k, w):
    """``nsub`` Heun substeps over ``h`` [s] of the state ``x`` (updated in place) with the actuator
    forces F [N] held. Returns the number of legs in contact at the start of the last substep."""
    dt = h / nsub
    dx1 = w[113:125]
    dx2 = w[125:137]
    xt = w[137:149]
    nc = 0
    for _ in range(nsub):
        nc = _legs(x, k, w)
        _dynamics(x, F, k, w, dx1)
        for j in range(12):
            xt[j] = x[j] + dt * dx1[j]
        _legs(xt, k, w)
        _dynamics(xt, F, k, w, dx2)
        for j in range(12):
            x[j] = x[j] + 0.5 * dt * (dx1[j] + dx2[j])
    return nc


def _outputs_example():
    p = SixDofPlatform()
    return p.x, p.static_forces(), p._k, p._w, p._out


@kernel(example=_outputs_example)
def sixdof_outputs(x, F, k, w, out):
    """The outputs now into ``out`` (38): qdd (6) at 0, xa, va, aa, F_stop (8 each) at 6, 14, 22, 30;
    the leg kinematics stay in ``w``."""
    _legs(x, k, w)
    dx = w[113:125]
    _dynamics(x, F, k, w, dx)
    for j in range(6):
        out[j] = dx[6 + j]
    a0, a1, a2, e0, e1, e2 = dx[6], dx[7], dx[8], dx[9], dx[10], dx[11]
    w0, w1, w2 = x[9], x[10], x[11]
    for i in range(8):
        j = 3 * i
        r0, r1, r2 = w[9 + j], w[10 + j], w[11 + j]
        # a_u = a + wd x r + w x (w x r)
        wr0, wr1, wr2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
        au0 = a0 + (e1 * r2 - e2 * r1) + (w1 * wr2 - w2 * wr1)
        au1 = a1 + (e2 * r0 - e0 * r2) + (w2 * wr0 - w0 * wr2)
        au2 = a2 + (e0 * r1 - e1 * r0) + (w0 * wr1 - w1 * wr0)
        vu0, vu1, vu2 = w[65 + j], w[66 + j], w[67 + j]
        ld = w[89 + i]
        # l_ddot = n . a_u + (|v_u|^2 - l_dot^2) / l
        out[22 + i] = (w[33 + j] * au0 + w[34 + j] * au1 + w[35 + j] * au2
                       + (vu0 * vu0 + vu1 * vu1 + vu2 * vu2 - ld * ld) / w[57 + i])
        out[6 + i] = w[97 + i]
        out[14 + i] = ld
        out[30 + i] = w[105 + i]


#: The platform's array (:attr:`SixDofPlatform.io`), which its compiled step reads and writes: the
#: forces held over a step, the outputs (an FMU adapter's, in the order of its variables), the
#: state, the sensors' noise, the kernels' work arrays and constants.
F_IN = 0                                        # actuator forces (8) [N]
O_Q, O_V, O_A, O_XA, O_VA, O_AA, O_XAM, O_AAM, O_FSTOP = 8, 14, 20, 26, 34, 42, 50, 58, 66  # the outputs
N_OUT = 59
X0 = 67                                         # the state (12): p, eta, v, omega
HITS, CONTACT, STEPS = 79, 80, 81               # end-stop hits, in contact, steps taken (for the caches)
N0 = 82                                         # the sensors' noise (sensors.noise_slots, 8 channels)
NX, NA, KX, KA, NOISE_I, PENDING, NOISE_DT, RMS_X, RMS_A = noise_slots(N0, 8)
HMAX, HALT = 105, 106
OUT = 107                                       # sixdof_outputs' array (38)
W = OUT + 38                                    # the kernels' work array (_W_SIZE)
K = W + _W_SIZE                                 # the kernels' constants (N_K)
N_K = 73
BX = K + N_K                                    # the sensors' noise blocks (sensors.BLOCK rows of 8 each)
BA = BX + 8 * BLOCK
IO_SIZE = BA + 8 * BLOCK

#: flags :func:`platform6_step` returns (as shakefmu.models.uniaxial's)
END_STOP, NOISE_DUE, NON_FINITE = 1, 2, 4


@kernel()
def platform6_outputs(io, k):
    """The outputs of the platform's array ``io`` from its state, noise and current forces (``k``:
    the kernels' constants, ``io[K:K + N_K]``)."""
    x, out = io[X0:X0 + 12], io[OUT:OUT + 38]
    sixdof_outputs(x, io[F_IN:F_IN + 8], k, io[W:W + _W_SIZE], out)
    for j in range(12):
        io[O_Q + j] = x[j]
    for j in range(30):
        io[O_A + j] = out[j]
    big = 0.0
    nan = False
    for i in range(8):
        io[O_XAM + i] = out[6 + i] + io[NX + i]
        io[O_AAM + i] = out[22 + i] + io[NA + i]
        f = abs(out[30 + i])
        if f != f:
            nan = True
        elif f > big:
            big = f
    io[O_FSTOP] = math.nan if nan else big


def _step6_example():
    p = SixDofPlatform()
    p.io[F_IN:F_IN + 8] = p.static_forces()
    return 0.0, 2.5e-4, p.io, p._k


@kernel(example=_step6_example)
def platform6_step(t, h, io, k):
    """One step from ``t`` of ``h`` [s] of the platform whose array is ``io``, its forces held over
    the step; the sensors' noise drawn at the step's end (one sample per step, or with
    ``io[NOISE_DT]`` > 0 one per grid point passed).

    Returns
    -------
    int
        END_STOP, NOISE_DUE and NON_FINITE, as they happened.
    """
    flags = 0
    x = io[X0:X0 + 12]
    nsub = max(1, int(math.ceil(h / io[HMAX] - 1e-9)))
    nc = sixdof_step(h, nsub, x, io[F_IN:F_IN + 8], k, io[W:W + _W_SIZE])
    io[STEPS] += 1.0
    if count_hit(io, nc > 0, CONTACT, HITS):
        flags |= END_STOP
    # a halting hit refuses the step: nothing more is drawn
    if not (flags and io[HALT] != 0.0) and draw_noise(t + h, io, N0, 8, BX, BA) > 0.0:
        flags |= NOISE_DUE
    platform6_outputs(io, k)
    total = 0.0
    for j in range(12):
        total += x[j]
    if not math.isfinite(total):
        flags |= NON_FINITE
    return flags


carray = None  # numba.carray, bound when the C entries below are compiled (shakefmu.models.jit.c_address)


@kernel()
def platform6_tick(t, h, io):
    """:func:`platform6_step` with the constants from the array."""
    return platform6_step(t, h, io, io[K:K + N_K])


@kernel()
def platform6_outputs_tick(t, h, io):
    """:func:`platform6_outputs` in the form of a step kernel (``t``, ``h`` unused)."""
    platform6_outputs(io, io[K:K + N_K])
    return 0


@c_entry(platform6_tick)
def platform6_step_c(t, h, io, n):
    """:func:`platform6_step` as a C function of the array's address and length (for an FMU's binary)."""
    return platform6_tick(t, h, carray(io, n))


@c_entry(platform6_outputs_tick)
def platform6_outputs_c(t, h, io, n):
    """:func:`platform6_outputs` as a C function (the binary's reads after new forces)."""
    return platform6_outputs_tick(t, h, carray(io, n))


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
    io : numpy.ndarray or None
        The array (``IO_SIZE`` floats) to keep the forces, outputs, state and sensor noise in (an FMU
        adapter's, which its binary steps); None: one of its own (no sensor noise).
    """

    def __init__(self, params=None, io=None):
        self.p = (params or SixDofParams()).validate()
        p = self.p
        self.geo = Geometry(p)
        self.stop = EndStop(0.5 * p.stroke, p.k_stop, p.c_stop)
        self._k = geometry_constants(self.geo.U, self.geo.B, self.geo.l0,
                                     list(p.cog) + list(np.ravel(p.inertia_cog)) + [p.mass, p.g, self.stop.half_stroke,
                                                                                  self.stop.k, self.stop.c])
        # a numpy array on both paths: the uncompiled kernels take views of it too
        self.io = io if io is not None else np.zeros(IO_SIZE)
        io = self.io
        io[K:K + N_K] = self._k
        io[HMAX] = p.h_max
        io[KX] = io[KA] = float(BLOCK)  # no block drawn yet
        self.x = io[X0:X0 + 12]  # p, eta, v, omega
        self._w = io[W:W + _W_SIZE]
        self._out = io[OUT:OUT + 38]
        self._step = compiled(platform6_step)
        self._signals = compiled(platform6_outputs)
        self._outputs = compiled(sixdof_outputs)
        self.reset()

    def reset(self):
        """At rest in the work-ready pose."""
        io = self.io
        self.x[:] = 0.0
        io[HITS] = io[CONTACT] = 0.0
        self._cache_key = self._raw_key = None
        self.refresh()

    stop_hits = array_property(HITS, "end-stop hits so far", int)
    _in_contact = array_property(CONTACT, "a leg is on an end stop", lambda v: bool(v != 0.0))
    @property
    def stop_force(self):
        """The largest end-stop force now [N]."""
        self.refresh()
        return float(self.io[O_FSTOP])

    def refresh(self):
        """Bring the array's outputs up to date with its state and forces."""
        self._signals(self.io, self._k)

    def get_state(self):
        return {"x": self.x.tolist(), "hits": self.stop_hits, "contact": self._in_contact}

    def set_state(self, s):
        self.x[:] = np.array(s["x"], float)
        io = self.io
        io[HITS] = float(int(s["hits"]))
        io[CONTACT] = 1.0 if s["contact"] else 0.0
        io[STEPS] += 1.0
        self._cache_key = self._raw_key = None
        self.refresh()

    def is_finite(self):
        return math.isfinite(sum(self.x.tolist()))  # (see HydraulicActuator.is_finite)

    # -- dynamics -------------------------------------------------------------------------------
    def step(self, h, F, t=0.0):
        """Advance by ``h`` [s] from ``t`` with the actuator forces ``F`` (8) [N] held.

        Returns
        -------
        int
            The flags of :func:`platform6_step`.
        """
        self.io[F_IN:F_IN + 8] = F
        return self.step_held(t, h)

    def step_held(self, t, h):
        """:meth:`step` from ``t`` [s] with the forces already in :attr:`io` (as an FMU adapter keeps them)."""
        return self._step(float(t), float(h), self.io, self._k)

    def derivative(self, x, F):
        """State derivative (12) at the state ``x`` for actuator forces ``F`` [N], and the actuator
        displacements and velocities there (for linearizations and checks).

        Returns
        -------
        tuple
            (dx, xa, va), numpy arrays of 12, 8 and 8.
        """
        w, dx = np.zeros(_W_SIZE), np.zeros(12)
        x = np.ascontiguousarray(x, float)
        legs, dyn = compiled(_legs), compiled(_dynamics)
        legs(x, self._k, w)
        dyn(x, np.ascontiguousarray(F, float), self._k, w, dx)
        return dx, w[_W_XA:_W_XA + 8].copy(), w[_W_LD:_W_LD + 8].copy()

    def outputs(self, F):
        """Kinematics and accelerations now, for the actuator forces ``F`` [N] (cached per state and F).

        Returns
        -------
        dict
            q (6) [m, rad], qd (6) [m/s, rad/s] (control point velocity, angular velocity),
            qdd (6) [m/s2, rad/s2], xa, va, aa (8 each) actuator displacement [m], velocity [m/s],
            acceleration [m/s2], F_stop (8) end-stop forces [N].
        """
        key = (self.io[STEPS], tuple(F))
        if self._cache_key == key:
            return self._cache
        o = self.output_array(F).copy()
        self._cache = {"q": self.x[:6].copy(), "qd": self.x[6:12].copy(), "qdd": o[0:6], "xa": o[6:14],
                       "va": o[14:22], "aa": o[22:30], "F_stop": o[30:38]}
        self._cache_key = key
        return self._cache

    def output_array(self, F):
        """:meth:`outputs` as the one array :func:`sixdof_outputs` fills: qdd (6), xa, va, aa, F_stop
        (8 each) at 0, 6, 14, 22, 30 (cached per state and F; the model overwrites it: copy to keep)."""
        key = (self.io[STEPS], tuple(F))
        if self._raw_key != key:
            self._outputs(self.x, np.array(key[1], float), self._k, self._w, self._out)
            self._raw_key = key
        return self._out

    def static_forces(self):
        """Actuator forces [N] that hold the platform at rest in the work-ready pose (least-norm)."""
        return static_forces(self.p)


__all__ = ["actuator_params", "SixDofParams", "SixDofPlatform", "Geometry", "rotation", "euler_rate_matrix", "skew",
           "N_ACT", "G0"]
