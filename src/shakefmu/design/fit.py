r"""Rational least-squares fit of the identified table dynamics (Nakata 2010, section 5).

Both measured transfer functions share the plant's poles, so they are fitted jointly with one
denominator and the paper's orders (eqs. 12-13):

.. math::
    \bar H_{x_a u}(s) = \frac{N_x(s)}{s\,D(s)} e^{-s t_d}, \qquad
    \bar H_{a_t u}(s) = \frac{s\,N_a(s)}{D(s)} e^{-s t_d}

with :math:`\deg N_x = \deg N_a = 2 + 2m`, :math:`\deg D = 5 + 2m` (numerator/denominator orders 2/6
for the displacement and 3/5 for the acceleration; :math:`m` specimen storeys add two each). The
structural roots at :math:`s = 0` are imposed, not fitted. :math:`t_d` is the delay the sampled
loop adds (half a control period of hold, plus any transport delay); the controllers compensate it.

The two are one table's responses: :math:`s^2 \bar H_{x_a u} / \bar H_{a_t u} = N / Z_b` is the
platform's mechanics, 1 at rest, and the specimen's zeros are both numerators' up to the base's
compliance. By default the fit ends with a polish in that form, :math:`N_x = k_x C Q_x`,
:math:`N_a = k_a C Q_a` with :math:`C` shared, :math:`Q_x, Q_a` quadratics and :math:`k_a` fixed by
the static ratio (``shared=False`` leaves the free fit).

Method: Sanathanan-Koerner iterations (the linearized weighted problem re-solved with the previous
denominator as weight) for each candidate delay, then a nonlinear polish of all coefficients and
the delay with :func:`scipy.optimize.least_squares` on the relative complex error, whose Jacobian
is analytic (each polynomial is a product of factors, so its log-derivatives are one division a
factor). Written here
because neither scipy nor python-control fits a rational model to frequency-response data; the
linear algebra is numpy's ``lstsq``.
"""
from dataclasses import asdict, dataclass, field
import json
import math

import numpy as np
from scipy import optimize

from ..errors import ConfigurationError


@dataclass
class PlantModel:
    """Identified uniaxial table model (coefficients in descending powers of s).

    Attributes
    ----------
    xa_num, xa_den : :math:`\\bar H_{x_a u}` [m/V] (``xa_den`` ends in 0: the integrator)
    at_num, at_den : :math:`\\bar H_{a_t u}` [m/s2/V] (``at_num`` ends in 0: the zero at s = 0)
    td : identified loop delay [s]
    noise_xa : displacement sensor noise RMS measured at rest [m]
    noise_at : accelerometer noise RMS measured at rest [m/s2]
    dt : control period of the identification [s]
    quality : fit errors over the band where the coherence is high
    meta : where the data came from
    """

    xa_num: list
    xa_den: list
    at_num: list
    at_den: list
    td: float
    noise_xa: float = 0.0
    noise_at: float = 0.0
    dt: float = 5e-4
    quality: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def tfs(self):
        """(H_xa_u, H_at_u) as python-control transfer functions (rational part, no delay)."""
        import control
        return control.tf(self.xa_num, self.xa_den), control.tf(self.at_num, self.at_den)

    def frf(self, f, delay=True):
        """Complex responses (xa/u, at/u) at frequencies ``f`` [Hz]."""
        s = 2j * np.pi * np.asarray(f, float)
        e = np.exp(-s * self.td) if delay else 1.0
        return (np.polyval(self.xa_num, s) / np.polyval(self.xa_den, s) * e,
                np.polyval(self.at_num, s) / np.polyval(self.at_den, s) * e)

    def save(self, path):
        with open(path, "w") as fh:
            json.dump(asdict(self), fh, indent=1)
            fh.write("\n")

    @classmethod
    def load(cls, path):
        try:
            with open(path) as fh:
                d = json.load(fh)
            return cls(**d)
        except (OSError, ValueError, TypeError) as e:
            raise ConfigurationError(f"{path}: not a shakefmu identified-model file ({e})") from None


def _unpack(theta, nd, nn):
    d = np.concatenate([[1.0], theta[:nd]])        # monic, descending, in s/w0
    nx = theta[nd:nd + nn + 1]
    na = theta[nd + nn + 1:nd + 2 * nn + 2]
    return d, nx, na


def _model(theta, nd, nn, p, td, w):
    d, nx, na = _unpack(theta, nd, nn)
    D = np.polyval(d, p)
    e = np.exp(-1j * w * td)
    return np.polyval(nx, p) / (p * D) * e, p * np.polyval(na, p) / D * e


def _sk(Hx, Ha, p, wx, wa, w, td, nd, nn, iters=30):
    """Sanathanan-Koerner iterations for one delay; returns theta and the weighted residual."""
    e = np.exp(1j * w * td)
    Hxc, Hac = Hx * e, Ha * e
    Dprev = np.ones_like(p)
    theta = None
    for _ in range(iters):
        # unknowns: d_1..d_nd (coefficients below the monic lead), nx (nn+1), na (nn+1)
        pw_d = np.stack([p ** k for k in range(nd - 1, -1, -1)], axis=1)
        pw_n = np.stack([p ** k for k in range(nn, -1, -1)], axis=1)
        sx = wx / (np.abs(Hxc) * np.abs(p * Dprev))
        sa = wa / (np.abs(Hac) * np.abs(Dprev))
        # xa: Hxc p D - Nx = 0
        Ax = np.hstack([(Hxc * p)[:, None] * pw_d, -pw_n, np.zeros_like(pw_n)]) * sx[:, None]
        bx = -(Hxc * p * p ** nd) * sx
        # at: Hac D - p Na = 0
        Aa = np.hstack([Hac[:, None] * pw_d, np.zeros_like(pw_n), -p[:, None] * pw_n]) * sa[:, None]
        ba = -(Hac * p ** nd) * sa
        A = np.vstack([Ax, Aa])
        b = np.concatenate([bx, ba])
        Ar = np.vstack([A.real, A.imag])
        br = np.concatenate([b.real, b.imag])
        theta, *_ = np.linalg.lstsq(Ar, br, rcond=None)
        d, _, _ = _unpack(theta, nd, nn)
        Dprev = np.polyval(d, p)
    return theta, _residual(theta, Hx, Ha, p, wx, wa, w, td, nd, nn)


def _res_vec(theta, Hx, Ha, p, wx, wa, w, td, nd, nn):
    mx, ma = _model(theta, nd, nn, p, td, w)
    r = np.concatenate([(mx / Hx - 1.0) * wx, (ma / Ha - 1.0) * wa])
    return np.concatenate([r.real, r.imag])


def _residual(theta, *args):
    r = _res_vec(theta, *args)
    return float(np.sqrt(np.mean(r ** 2)))


def _to_s(c, w0):
    """Polynomial in p = s/w0 -> polynomial in s (descending)."""
    n = len(c) - 1
    return np.asarray(c, float) * w0 ** -np.arange(n, -1, -1.0)


def _mirror_rhp(roots):
    return np.where(roots.real > 0, -roots.real + 1j * roots.imag, roots)


def _cancelling_pairs(theta, nd, nn, tol=0.05):
    """Number of complex pole pairs with a zero pair of *both* numerators within ``tol`` (relative)."""
    d, nx, na = _unpack(theta, nd, nn)
    zx = np.roots(nx) if len(nx) > 1 else np.zeros(0)
    za = np.roots(na) if len(na) > 1 else np.zeros(0)
    n = 0
    for q in np.roots(d):
        if q.imag <= 0:
            continue
        near = [z.size and np.min(np.abs(z - q)) < tol * abs(q) for z in (zx, za)]
        n += all(near)
    return n


def _n_params(deg):
    return deg  # one per real factor, two per quadratic: always the degree


def _factor_params(roots):
    """Log-parameters of monic stable factors whose roots are ``roots`` mirrored into the LHP."""
    r = list(_mirror_rhp(np.asarray(roots, complex)))
    r = [complex(-abs(z.real) - 1e-6, z.imag) if z.real >= -1e-6 else z for z in r]
    pairs = [z for z in r if z.imag > 1e-9]
    reals = sorted([z.real for z in r if abs(z.imag) <= 1e-9])
    out = []
    for z in pairs:
        out += [math.log(-2 * z.real), math.log(abs(z) ** 2)]
    while len(reals) >= 2:
        a, b = reals.pop(), reals.pop()
        out += [math.log(-(a + b)), math.log(a * b)]
    if reals:
        out.append(math.log(-reals[0]))
    return out


def _factor_poly(x, deg):
    """Monic polynomial of degree ``deg`` from :func:`_factor_params` output (quadratics first)."""
    # np.exp, not math.exp: a trial step of the optimizer may overflow, and an infinite residual
    # makes least_squares shrink its trust region instead of failing
    # np.convolve is np.polymul's own product, without its poly1d objects (which were half of an
    # identification's time): every factor is monic, so no leading zero is there to trim
    c = np.array([1.0])
    i = 0
    while deg - (i // 2) * 2 >= 2 and i + 1 < len(x) and (len(x) - i) >= 2:
        c = np.convolve(c, [1.0, np.exp(x[i]), np.exp(x[i + 1])])
        i += 2
    if i < len(x):
        c = np.convolve(c, [1.0, np.exp(x[i])])
    return c


def _factor_values(x, deg, p):
    """:func:`_factor_poly`'s polynomial at ``p``, factor by factor, with the derivatives of its log.

    Returns
    -------
    val : complex ndarray
        The polynomial at ``p``.
    dlog : list of complex ndarray
        Per parameter in ``x``, d log(val) / dx.
    dlog0 : list of float
        Per parameter, d log(val(0)) / dx: the constant term's share (1 for a factor's constant, 0
        for a quadratic's middle coefficient).
    """
    val = np.ones_like(p)
    dlog, dlog0 = [], []
    i = 0
    while deg - (i // 2) * 2 >= 2 and i + 1 < len(x) and (len(x) - i) >= 2:
        ea, eb = np.exp(x[i]), np.exp(x[i + 1])
        q = p * p + ea * p + eb
        val = val * q
        dlog += [ea * p / q, eb / q]
        dlog0 += [0.0, 1.0]
        i += 2
    if i < len(x):
        ea = np.exp(x[i])
        q = p + ea
        val = val * q
        dlog.append(ea / q)
        dlog0.append(1.0)
    return val, dlog, dlog0


def _jacobian(cols_x, cols_a):
    """The real Jacobian of :func:`_res_vec` from its complex columns (d ux/dx, d ua/dx per
    parameter; 0 where a response does not depend on it), rows in :func:`_res_vec`'s order."""
    n = next(c.size for c in cols_x if not np.isscalar(c))
    jc = np.empty((2 * n, len(cols_x)), complex)
    for k, (cx, ca) in enumerate(zip(cols_x, cols_a)):
        jc[:n, k] = cx
        jc[n:, k] = ca
    return np.vstack([jc.real, jc.imag])


def _polish(fun, x0, td_max, jac, td_min=0.0):
    """Nonlinear least-squares polish of ``x0`` (its last entry the loop delay in ms, kept causal and
    at most ``td_max`` [s]) with the analytic Jacobian ``jac`` (finite differences cost a residual
    per parameter and were nine tenths of an identification's fit); returns scipy's solution."""
    lo = np.full(x0.size, -np.inf)
    hi = np.full(x0.size, np.inf)
    # a given delay (td_min = td_max): scipy needs lo < hi, so the bound is opened by a hair
    lo[-1], hi[-1] = td_min * 1e3, max(td_max, td_min * (1 + 1e-9) + 1e-12) * 1e3
    x0[-1] = min(max(x0[-1], lo[-1]), hi[-1])
    with np.errstate(all="ignore"):
        return optimize.least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                                      max_nfev=4000)


def _shared_polish(theta, td, nd, nn, n_extra, w0, fun_args, td_max, td_min=0.0):
    """Refit ``theta`` with the numerators ``kx C Qx`` and ``ka C Qa``: ``C`` (degree ``n_extra``) shared,
    ``Qx`` and ``Qa`` quadratics, ``ka`` set by a static ratio of 1. Returns (theta, td, cost)."""
    d0, nx0, na0 = _unpack(theta, nd, nn)
    c0, q0 = _split_zeros(nx0, na0, n_extra)
    nq = nn - n_extra
    # both quadratics start as nx's: their ratio is 1 within the band (the base-support modes lie above it)
    x0 = np.concatenate([_factor_params(np.roots(d0)), [nx0[0]], _factor_params(c0) if n_extra else [],
                         _factor_params(q0), _factor_params(q0), [td * 1e3]])

    def unpack(x):
        i = 0
        d = _factor_poly(x[i:i + nd], nd); i += nd
        kx = x[i]; i += 1
        c = _factor_poly(x[i:i + n_extra], n_extra) if n_extra else np.array([1.0]); i += n_extra
        qx = _factor_poly(x[i:i + nq], nq); i += nq
        qa = _factor_poly(x[i:i + nq], nq); i += nq
        # H_at / (s^2 H_xa) = Na / (w0^2 Nx) in p = s / w0: 1 at p = 0
        ka = kx * w0 * w0 * qx[-1] / qa[-1]
        return np.concatenate([d[1:], kx * np.convolve(c, qx), ka * np.convolve(c, qa)]), x[i] * 1e-3

    def fun(x):
        th, td_ = unpack(x)
        return _res_vec(th, *fun_args, td_, nd, nn)

    Hx, Ha, p, wx, wa, w = fun_args

    def jac(x):
        # mx = kx C Qx / (p D) e, ma = ka p C Qa / D e, ka = kx w0^2 Qx(0) / Qa(0), e = exp(-j w td)
        i = 0
        D, dD, _ = _factor_values(x[i:i + nd], nd, p); i += nd
        kx = x[i]; i += 1
        C, dC, _ = _factor_values(x[i:i + n_extra], n_extra, p); i += n_extra
        xqx, xqa = x[i:i + nq], x[i + nq:i + 2 * nq]
        Qx, dQx, dQx0 = _factor_values(xqx, nq, p)
        Qa, dQa, dQa0 = _factor_values(xqa, nq, p); i += 2 * nq
        e = np.exp(-1j * w * x[i] * 1e-3)
        ka = kx * w0 * w0 * _factor_poly(xqx, nq)[-1] / _factor_poly(xqa, nq)[-1]  # as unpack's
        bx = C * Qx / (p * D) * e / Hx * wx  # d ux / d kx
        ba = p * C * Qa / D * e / Ha * wa
        sx, sa = kx * bx, ka * ba            # d ux / d log mx, d ua / d log ma
        cx = [-sx * g for g in dD] + [bx] + [sx * g for g in dC] + [sx * g for g in dQx] + [0.0] * nq
        ca = ([-sa * g for g in dD] + [ka / kx * ba] + [sa * g for g in dC] + [sa * g0 for g0 in dQx0]
              + [sa * (g - g0) for g, g0 in zip(dQa, dQa0)])
        dt = -1j * w * 1e-3
        return _jacobian(cx + [sx * dt], ca + [sa * dt])

    sol = _polish(fun, x0, td_max, jac, td_min)
    th, td_ = unpack(sol.x)
    if not (np.all(np.isfinite(th)) and td_ >= 0):
        raise ConfigurationError("fit: the shared-zeros polish failed (no finite solution); fit freely "
                                 "(shared=False) to see the unconstrained model")
    return th, td_, float(sol.cost)


def _split_zeros(nx, na, n_shared):
    """A start for the shared-zeros fit: the ``n_shared`` zeros of ``nx`` nearest to zeros of ``na``
    (whole conjugate pairs), and the rest of ``nx``'s."""
    zx, za = np.roots(nx), np.roots(na)
    groups = [[z, z.conjugate()] if z.imag > 1e-9 else [z] for z in zx if z.imag >= -1e-9]
    groups.sort(key=lambda g: np.min(np.abs(za - g[0])) / max(abs(g[0]), 1e-12))
    shared, rest = [], []
    for g in groups:
        # the degrees' parities agree (deg nx = n_shared + 2), so the real zeros always fill the count
        (shared if len(shared) + len(g) <= n_shared else rest).extend(g)
    return np.array(shared, complex), np.array(rest, complex)


def fit_plant(f, Hx, Ha, coh_x, coh_a, band=(0.1, 30.0), n_extra=0, coh_min=0.8, td_max=2e-3, f_scale=None,
              shared=True, td_min=0.0):
    """Fit the joint rational model to measured responses.

    Parameters
    ----------
    f : frequencies [Hz]; Hx, Ha : measured xa/u [m/V] and at/u [m/s2/V]
    coh_x, coh_a : their coherences [1]
    band : frequency band used [Hz]
    n_extra : extra pole/zero pairs (2 per specimen storey)
    coh_min : bins with lower coherence are left out [1]
    td_max : largest delay searched [s]
    td_min : smallest delay searched [s]
    f_scale : frequency normalization [Hz] (default: geometric middle of the band)
    shared : bool
        Fit the two responses as one table's: the specimen's zeros shared by both numerators, and
        their ratio :math:`H_{a_t u} / (s^2 H_{x_a u})` exactly 1 at rest (it is the platform's
        mechanics, :math:`Z_b / N` in eqs. 12-13, whose static value is 1: the base carries no static
        force of the motion). False fits every coefficient freely (two sensors whose calibrations
        disagree, say).

    Returns
    -------
    PlantModel
        Without noise levels; ``quality`` holds RMS/max magnitude [dB] and phase [deg] errors.
    """
    f = np.asarray(f, float)
    sel = (f >= band[0]) & (f <= band[1]) & (np.asarray(coh_x) >= coh_min) & (np.asarray(coh_a) >= coh_min)
    sel &= np.isfinite(Hx) & np.isfinite(Ha) & (np.abs(Hx) > 0) & (np.abs(Ha) > 0)
    nd, nn = 5 + n_extra, 2 + n_extra
    n_unknown = nd + 2 * (nn + 1)
    if sel.sum() < 2 * n_unknown:
        raise ConfigurationError(f"fit: only {int(sel.sum())} frequency bins in {band[0]}-{band[1]} Hz have "
                                 f"coherence >= {coh_min}; at least {2 * n_unknown} are needed (longer or "
                                 "stronger excitation?)")
    fs_, Hx_, Ha_ = f[sel], np.asarray(Hx)[sel], np.asarray(Ha)[sel]
    # weights: coherence-based confidence, and equal weight per decade (bins are linear in f)
    cx, ca = np.asarray(coh_x)[sel], np.asarray(coh_a)[sel]
    dec = 1.0 / np.sqrt(np.maximum(fs_, 1e-9))
    wx = np.sqrt(cx / np.maximum(1 - cx, 1e-3)) * dec
    wa = np.sqrt(ca / np.maximum(1 - ca, 1e-3)) * dec
    wx, wa = wx / wx.mean(), wa / wa.mean()
    w0 = 2 * np.pi * (f_scale or math.sqrt(max(band[0], 0.1) * band[1]) * 3.0)
    w = 2 * np.pi * fs_
    p = 1j * w / w0
    nfd, nfn = _n_params(nd), _n_params(nn)

    def unpack(x):
        i = 0
        d = _factor_poly(x[i:i + nfd], nd); i += nfd
        nx = x[i] * _factor_poly(x[i + 1:i + 1 + nfn], nn); i += 1 + nfn
        na = x[i] * _factor_poly(x[i + 1:i + 1 + nfn], nn); i += 1 + nfn
        return np.concatenate([d[1:], nx, na]), x[i] * 1e-3

    def fun(x):
        th, td_ = unpack(x)
        return _res_vec(th, Hx_, Ha_, p, wx, wa, w, td_, nd, nn)

    def jac(x):
        # mx = gx Nx / (p D) e, ma = ga p Na / D e, e = exp(-j w td)
        i = 0
        D, dD, _ = _factor_values(x[i:i + nfd], nd, p); i += nfd
        gx = x[i]; Nx, dNx, _ = _factor_values(x[i + 1:i + 1 + nfn], nn, p); i += 1 + nfn
        ga = x[i]; Na, dNa, _ = _factor_values(x[i + 1:i + 1 + nfn], nn, p); i += 1 + nfn
        e = np.exp(-1j * w * x[i] * 1e-3)
        bx = Nx / (p * D) * e / Hx_ * wx     # d ux / d gx
        ba = p * Na / D * e / Ha_ * wa
        sx, sa = gx * bx, ga * ba            # d ux / d log mx, d ua / d log ma
        cx = [-sx * g for g in dD] + [bx] + [sx * g for g in dNx] + [0.0] * (1 + nfn)
        ca = [-sa * g for g in dD] + [0.0] * (1 + nfn) + [ba] + [sa * g for g in dNa]
        dt = -1j * w * 1e-3
        return _jacobian(cx + [sx * dt], ca + [sa * dt])

    # The band rarely pins the modes above it (the base support sits far above 30 Hz), and a
    # linearized fit at full order then spends that pole pair on noise. So: start from fits with
    # r = 0, 1, ... pole pairs left out, put the left-out pairs well damped beyond the band, and
    # polish every start in a stable, minimum-phase parametrization (each polynomial a gain times
    # factors (p + e^a) and (p^2 + e^b p + e^c)). The best polished fit wins.
    candidates, notes = [], []
    for r in range(0, nn // 2 + 1):
        ndr, nnr = nd - 2 * r, nn - 2 * r
        best = None
        for td in (np.linspace(td_min, td_max, 41) if td_max > td_min else [td_min]):  # given: one start
            theta, res = _sk(Hx_, Ha_, p, wx, wa, w, td, ndr, nnr)
            if best is None or res < best[2]:
                best = (theta, td, res)
        d0, nx0, na0 = _unpack(best[0], ndr, nnr)
        for j in range(r):
            wh = (4.0 + 2.0 * j) * 2 * np.pi * band[1] / w0
            d0 = np.polymul(d0, [1.0, 0.4 * wh, wh * wh])
            nx0 = np.polymul(nx0, [1.0, 0.4 * 0.9 * wh, (0.9 * wh) ** 2]) / (0.9 * wh / wh) ** 2
            na0 = np.polymul(na0, [1.0, 0.4 * 1.1 * wh, (1.1 * wh) ** 2]) / (1.1 * wh / wh) ** 2
        x0 = np.concatenate([_factor_params(np.roots(d0)), [nx0[0]], _factor_params(np.roots(nx0)),
                             [na0[0]], _factor_params(np.roots(na0)), [best[1] * 1e3]])
        sol = _polish(fun, x0, td_max, jac, td_min)
        th, td_ = unpack(sol.x)
        if np.all(np.isfinite(th)) and td_ >= 0:
            candidates.append((float(sol.cost), th, td_, r, _cancelling_pairs(th, nd, nn)))
    if not candidates:
        raise ConfigurationError("fit: the nonlinear least-squares polish failed (no finite solution)")
    # a pole pair cancelled by zeros of both numerators is noise being fitted, not a plant mode
    # A delay on its bound is no optimum of the delay: the polish traded it against the pole pairs
    # put beyond the band. Such a fit is taken only if every one is there, before the cancelling
    # pairs are weighed (measured: a 40 s identification with a specimen chose 2 ms, cost 0.67 and
    # 1.2 deg RMS phase error, over 0.27 ms, cost 0.17 and 0.73 deg, whose specimen pair the
    # valve barely excites)
    interior = [c for c in candidates if c[2] < 0.99 * td_max or td_max <= td_min] or candidates
    clean = [c for c in interior if not c[4]] or interior
    cost_free, theta, td, r_used, cancel = min(clean, key=lambda c: c[0])
    if cancel:
        notes.append(f"{cancel} pole pair(s) nearly cancelled by zeros of both numerators (a mode the valve "
                     "barely excites, e.g. a specimen on a stiff actuator, or one the band does not pin)")
    if shared:
        theta, td, cost_shared = _shared_polish(theta, td, nd, nn, n_extra, w0, fun_args=(Hx_, Ha_, p, wx, wa, w),
                                                td_max=td_max, td_min=td_min)
        what = "share the specimen's zeros and a static ratio of 1" if n_extra else "have a static ratio of 1"
        notes.append(f"fitted as one table's: the responses {what} (cost {cost_shared:.4g}; {cost_free:.4g} "
                     "fitted freely)")
    d, nx, na = _unpack(theta, nd, nn)
    d_s, nx_s, na_s = _to_s(d, w0), _to_s(nx, w0), _to_s(na, w0)
    # H in p is the same function, only the polynomial variable changed:
    # H_x = Nx(s/w0) / ((s/w0) D(s/w0)) = w0 Nx_s / (s D_s); H_a = Na_s s / (w0 D_s)
    nx_s = nx_s * w0
    na_s = na_s / w0
    k = d_s[0]
    model = PlantModel(xa_num=(nx_s / k).tolist(), xa_den=(np.polymul(d_s, [1.0, 0.0]) / k).tolist(),
                       at_num=(np.polymul(na_s, [1.0, 0.0]) / k).tolist(), at_den=(d_s / k).tolist(), td=td)
    mx, ma = model.frf(fs_)
    q = {}
    for name, m_, h_ in (("xa", mx, Hx_), ("at", ma, Ha_)):
        db = 20 * np.log10(np.abs(m_ / h_))
        ph = np.degrees(np.angle(m_ / h_))
        q[name] = {"mag_rms_db": float(np.sqrt(np.mean(db ** 2))), "mag_max_db": float(np.max(np.abs(db))),
                   "phase_rms_deg": float(np.sqrt(np.mean(ph ** 2))), "phase_max_deg": float(np.max(np.abs(ph)))}
    q["band_hz"] = [float(fs_.min()), float(fs_.max())]
    q["bins"] = int(sel.sum())
    q["notes"] = notes
    q["start_pairs_beyond_band"] = r_used
    model.quality = q
    return model
