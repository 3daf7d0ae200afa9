"""The uniaxial and 6-DOF loops stepped directly in Python, without a master or FMI: the same model
and controller classes the FMUs wrap, in the order of the shipped Gauss-Seidel systems.

A quick way to study designs, and the floor under the master's own cost; the FMU systems remain
the product. Built from the objects a system's adapters made, these loops give that system's
signals to 1e-12 of their peak (uniaxial, the reference looked up at the times the FMUs round to
the nanosecond) and bit for bit (6-DOF): tests/system/test_direct.py.
"""
import numpy as np

from ..models.hydraulics import ActuatorParams, HydraulicActuator
from ..models.sensors import NOISE_A, NOISE_X, Sensor
from ..models.specimen import ShearBuilding
from ..models.uniaxial import UniaxialParams, UniaxialPlatform


def simulate_uniaxial(controller, ref, t_end, act=None, plat=None, specimen=None, step=2.5e-4, decimation=2,
                      noise_xa=NOISE_X, noise_at=NOISE_A, seed=1, preview=0.0, with_pressure=False):
    """Run the table under ``controller`` on a reference.

    Parameters
    ----------
    controller : callable ``(a, v, d, xa_m) -> u``
        Reference acceleration [m/s2], velocity [m/s], displacement [m] (``preview`` s ahead) and
        measured actuator displacement [m] -> valve command [V]; called every ``decimation`` steps.
    ref : :class:`~shakefmu.signals.reference.Reference`
    t_end : run length [s]
    act, plat : parameter sets (defaults: docs/design.md section 5)
    specimen : SpecimenParams or None
    step : plant exchange step [s]; ``decimation`` : control period in steps
    noise_xa, noise_at : sensor noise RMS [m], [m/s2]; ``seed`` as the platform FMU's
    preview : how far ahead the controller sees the reference [s]
    with_pressure : also pass the actuator load pressure [Pa] as a fifth argument

    Returns
    -------
    dict of arrays at the control rate: ``t``, ``a_ref``, ``at_m``, ``xa``, ``u``
    """
    a = HydraulicActuator(act or ActuatorParams())
    p = UniaxialPlatform(plat or UniaxialParams())
    sp = ShearBuilding(specimen) if specimen is not None else None
    s_xa = Sensor(noise_xa, 0.0, seed)
    s_at = Sensor(noise_at, 0.0, int(seed) + 7919)
    s_xa.sample()
    s_at.sample()
    n_ticks = int(round(t_end / step))
    n_ctrl = n_ticks // decimation
    out = {k: np.zeros(n_ctrl) for k in ("t", "a_ref", "at_m", "xa", "u")}
    u = 0.0
    Fs = 0.0
    k = 0
    for n in range(n_ticks):
        t = n * step
        if n % decimation == 0:
            ra, rv, rd = ref.at(t + preview)
            if with_pressure:
                u = controller(ra, rv, rd, s_xa.read(p.xa), a.load_pressure)
            else:
                u = controller(ra, rv, rd, s_xa.read(p.xa))
        Fa = a.force
        p.step(step, Fa, Fs)
        s_xa.sample()
        s_at.sample()
        a.step(step, u, p.xa, p.va)
        if sp is not None:
            sp.step(step, p.accelerations(a.force, Fs)[0])
            Fs = sp.base_shear
        if (n + 1) % decimation == 0:
            tn = (n + 1) * step
            out["t"][k] = tn
            out["a_ref"][k] = ref.at(tn)[0]
            out["at_m"][k] = s_at.read(p.accelerations(a.force, Fs)[0])
            out["xa"][k] = p.xa
            out["u"][k] = u
            k += 1
    return out


def simulate_sixdof(controller, refs, t_end, plat=None, act=None, step=2.5e-4, decimation=2,
                    noise_xa=NOISE_X, noise_aa=NOISE_A, seed=1, record_every=1, preview=0.0):
    """Run the 6-DOF table (platform + eight actuators) under ``controller`` without FMI.

    Parameters
    ----------
    controller : object with ``step(a_ref, v_ref, d_ref, xa_m, aa_m, pL) -> u`` (arrays; 6, 6, 6, 8, 8, 8
        -> 8) [task units, m, m/s2, Pa -> V], called every ``decimation`` steps
    refs : sequence of six :class:`~shakefmu.signals.reference.Reference` or None (DOF at rest)
    t_end : run length [s]
    plat, act : SixDofParams and ActuatorParams (defaults: the ADC paper's table); the actuators start
        preloaded with the static forces
    step : plant exchange step [s]; ``decimation`` : control period in steps
    noise_xa, noise_aa : actuator displacement and acceleration sensor noise RMS [m], [m/s2]
    record_every : keep every n-th control sample
    preview : how far ahead the controller sees the references [s] (``SixDofMotion.preview``)

    Returns
    -------
    dict of arrays: ``t`` (n), ``a_ref``, ``q``, ``qdd`` (n x 6), ``xa``, ``u``, ``pL`` (n x 8)
    """
    from dataclasses import replace

    from ..models.sensors import SensorBank
    from ..models.sixdof import SixDofParams, SixDofPlatform, actuator_params

    p = SixDofPlatform(plat or SixDofParams())
    base = act or actuator_params()
    acts = [HydraulicActuator(replace(base, pL0=float(f / base.A))) for f in p.static_forces()]
    s_xa = SensorBank(8, noise_xa, 0.0, seed)
    s_aa = SensorBank(8, noise_aa, 0.0, int(seed) + 7919)
    s_xa.sample()
    s_aa.sample()
    n_ticks = int(round(t_end / step))
    n_rec = n_ticks // (decimation * record_every)
    out = {"t": np.zeros(n_rec)}
    out.update({k: np.zeros((n_rec, 6)) for k in ("a_ref", "q", "qdd")})
    out.update({k: np.zeros((n_rec, 8)) for k in ("xa", "u", "pL")})
    zero = (0.0, 0.0, 0.0)
    u = np.zeros(8)
    F = np.array([a.force for a in acts])
    k = 0
    for n in range(n_ticks):
        t = n * step
        if n % decimation == 0:
            trip = [r.at(t + preview) if r is not None else zero for r in refs]
            ra, rv, rd = (np.array([x[i] for x in trip]) for i in range(3))
            o = p.outputs(F)
            pL = np.array([a.load_pressure for a in acts])
            u = controller.step(ra, rv, rd, s_xa.read(o["xa"]), s_aa.read(o["aa"]), pL)
        p.step(step, F)
        s_xa.sample()
        s_aa.sample()
        o = p.outputs(F)
        for i, a in enumerate(acts):
            a.step(step, u[i], o["xa"][i], o["va"][i])
        F = np.array([a.force for a in acts])
        if (n + 1) % (decimation * record_every) == 0 and k < n_rec:
            tn = (n + 1) * step
            o = p.outputs(F)
            out["t"][k] = tn
            out["a_ref"][k] = [r.at(tn)[0] if r is not None else 0.0 for r in refs]
            out["q"][k] = o["q"]
            out["qdd"][k] = o["qdd"]
            out["xa"][k] = o["xa"]
            out["u"][k] = u
            out["pL"][k] = [a.load_pressure for a in acts]
            k += 1
    return out
