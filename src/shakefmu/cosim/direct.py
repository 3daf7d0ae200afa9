"""The uniaxial loop stepped directly in Python, without FMI: the same model and controller classes
the FMUs wrap, in the order of the shipped Gauss-Seidel systems.

It is the no-FMI floor of the benchmarks and a quick way to study designs; the FMU systems remain
the product (their results agree with this loop to within the sensor-noise draw order).
"""
import numpy as np

from ..models.hydraulics import ActuatorParams, HydraulicActuator
from ..models.sensors import Sensor
from ..models.specimen import ShearBuilding
from ..models.uniaxial import UniaxialParams, UniaxialPlatform


def simulate_uniaxial(controller, ref, t_end, act=None, plat=None, specimen=None, step=2.5e-4, decimation=2,
                      noise_xa=2.0e-6, noise_at=0.01, seed=1, preview=0.0, with_pressure=False):
    """Run the table under ``controller`` on a reference.

    Parameters
    ----------
    controller : callable ``(a, v, d, xa_m) -> u``
        Reference acceleration [m/s2], velocity [m/s], displacement [m] (``preview`` s ahead) and
        measured actuator displacement [m] -> valve command [V]; called every ``decimation`` steps.
    ref : :class:`~shakefmu.signals.reference.Reference`
    t_end : run length [s]
    act, plat : parameter sets (defaults: DESIGN.md section 5)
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
