"""Sensor realism: seeded white measurement noise and optional quantization."""
import math

import numpy as np

from .checks import nonnegative
from .jit import kernel

#: sensor noise of the shipped tables (RMS, white at the plant rate): displacement [m], acceleration [m/s2]
NOISE_X, NOISE_A = 2.0e-6, 0.01

#: noise samples drawn at a time: one draw of n normals gives the same sequence as n draws of one
#: (numpy's Generator), at a fraction of the cost per sample
BLOCK = 1024


@kernel()
def quantize(y, r):
    """``y`` rounded to the nearest multiple of ``r`` > 0, ties to even (Python's ``r * round(y / r)``)."""
    q = y / r
    f = math.floor(q)
    d = q - f
    if d > 0.5 or (d == 0.5 and f % 2.0 != 0.0):
        f += 1.0
    return r * f


def noise_slots(n0, w):
    """The slots of two sensor banks' noise in a model's array, from ``n0`` on, for banks of ``w``
    channels (as :func:`draw_noise` reads them): the current samples of the first and second bank
    (``w`` each), how far each one's block is used, the samples drawn so far, those still to draw,
    the sampling period (0: one a step), and the two noise RMS (0: no noise)."""
    k = n0 + 2 * w
    return n0, n0 + w, k, k + 1, k + 2, k + 3, k + 4, k + 5, k + 6


@kernel()
def draw_noise(t_end, io, n0, w, bx, ba):
    """The noise samples of two sensor banks of ``w`` channels for a step that ends at ``t_end`` [s],
    taken from their blocks at ``io[bx:]`` and ``io[ba:]`` as far as they go (the slots from ``n0``
    on: :func:`noise_slots`): one sample a step, or one a point of the sampling period's grid passed.

    Returns
    -------
    float
        The samples still to draw (a block ran out: Python draws the next, :func:`draw_pending`).
    """
    kx = n0 + 2 * w
    ka, drawn, pending, rx, ra = kx + 1, kx + 2, kx + 3, kx + 5, kx + 6
    draws = noise_due(t_end, io[kx + 4], io[drawn])
    io[drawn] += draws
    io[pending] += draws
    while io[pending] > 0.0:
        if (io[rx] > 0.0 and io[kx] >= BLOCK) or (io[ra] > 0.0 and io[ka] >= BLOCK):
            break
        if io[rx] > 0.0:
            b = bx + w * int(io[kx])
            for i in range(w):
                io[n0 + i] = io[b + i]
            io[kx] += 1.0
        if io[ra] > 0.0:
            b = ba + w * int(io[ka])
            for i in range(w):
                io[n0 + w + i] = io[b + i]
            io[ka] += 1.0
        io[pending] -= 1.0
    return io[pending]


def draw_pending(io, pending, sensors):
    """The samples a compiled step left to draw (``io[pending]``: a block ran out), drawn here,
    each of ``sensors`` one a draw, as :func:`draw_noise` would have."""
    while io[pending] > 0.0:
        for s in sensors:
            s.sample()
        io[pending] -= 1.0


@kernel()
def noise_due(t_end, dt, drawn):
    """The noise samples a step that ends at ``t_end`` [s] draws: one (``dt`` <= 0), or one for each
    point of the grid of period ``dt`` [s] passed, ``drawn`` of them drawn so far."""
    if dt <= 0.0:
        return 1.0
    return max(0.0, math.floor(t_end / dt + 1e-6) - drawn)


class _Noise:
    """Seeded white noise drawn :data:`BLOCK` samples at a time; the state is the generator's at the
    start of the current block and the number of samples taken from it.

    With ``store`` = (array, slot, offset) the block is kept in ``array[offset:offset + BLOCK]`` and
    the number taken in ``array[slot]``, where a compiled step takes its samples (see
    :func:`draw_noise`)."""

    def __init__(self, rms, seed, shape=(), store=None):
        self.rms = rms
        self.shape = shape
        self.rng = np.random.Generator(np.random.PCG64(int(seed)))
        self._start = None  # the generator's state when the current block was drawn
        self._store = store
        self._block = ()
        self._k = 0
        if store is not None:
            store[0][store[1]] = float(BLOCK)  # none drawn

    def _draw(self):
        self._start = self.rng.bit_generator.state
        b = self.rms * self.rng.standard_normal((BLOCK,) + self.shape)
        if self._store is not None:  # a row after row (a bank's samples of one instant together)
            io, slot, off = self._store
            io[off:off + b.size] = b.ravel().tolist()
            io[slot] = 0.0
            return
        self._block = b.tolist() if not self.shape else b
        self._k = 0

    @property
    def used(self):
        """Samples taken from the current block."""
        if self._store is not None:
            return int(self._store[0][self._store[1]])
        return self._k

    def next(self):
        st = self._store
        if st is not None:
            io, slot, off = st
            if io[slot] >= BLOCK:
                self._draw()
            k = int(io[slot])
            io[slot] = k + 1.0
            if self.shape:
                n = self.shape[0]
                return np.array(io[off + n * k:off + n * (k + 1)], float)
            return float(io[off + k])
        if self._k >= len(self._block):
            self._draw()
        x = self._block[self._k]
        self._k += 1
        return x

    def get_state(self):
        if self._start is None:
            return {"rng": self.rng.bit_generator.state, "used": 0}
        return {"rng": self._start, "used": self.used}

    def set_state(self, s):
        self.rng.bit_generator.state = s["rng"]
        self._start, self._block, self._k = None, (), 0
        if self._store is not None:
            self._store[0][self._store[1]] = float(BLOCK)
        used = int(s.get("used", 0))
        if used:
            self._draw()
            if self._store is not None:
                self._store[0][self._store[1]] = float(used)
            else:
                self._k = used


class Sensor:
    """A transducer that adds zero-mean Gaussian noise and rounds to a resolution.

    Parameters
    ----------
    noise_rms : float
        Standard deviation of the additive white noise, in the unit of the measured quantity.
    resolution : float
        Quantization step (e.g. range / 2**16); 0 disables quantization.
    seed : int
        Seed of the noise generator (PCG64), so runs are repeatable.
    name : str
        For messages.
    store : tuple or None
        (array, noise slot, block-count slot, block offset): keep the current sample, the block and
        how far it is used in a model's array (its compiled step reads them there).
    """

    def __init__(self, noise_rms=0.0, resolution=0.0, seed=0, name="sensor", store=None):
        self.noise_rms = nonnegative(name, "noise_rms", noise_rms)
        self.resolution = nonnegative(name, "resolution", resolution)
        self._noise = _Noise(self.noise_rms, seed, store=None if store is None else (store[0], store[2], store[3]))
        self._cell = None if store is None else (store[0], store[1])
        self.noise = 0.0

    @property
    def noise(self):
        """The current noise sample."""
        c = self._cell
        return self._noise_value if c is None else float(c[0][c[1]])

    @noise.setter
    def noise(self, x):
        c = self._cell
        if c is None:
            self._noise_value = x
        else:
            c[0][c[1]] = float(x)

    def sample(self):
        """Draw the noise of the next sample (call once per sampling instant)."""
        if self.noise_rms > 0.0:
            self.noise = self._noise.next()
        return self.noise

    def read(self, value):
        """Measured value for the true ``value`` with the current noise sample."""
        y = value + self.noise
        r = self.resolution
        return quantize(y, r) if r > 0.0 else y

    def get_state(self):
        return {"noise": self.noise, **self._noise.get_state()}

    def set_state(self, s):
        self.noise = float(s["noise"])
        self._noise.set_state(s)


class SensorBank:
    """``n`` like transducers drawn together: seeded white noise and optional quantization per channel.

    Parameters
    ----------
    n : number of channels
    noise_rms, resolution, seed, name : as :class:`Sensor` (one value for all channels)
    store : tuple or None
        As :class:`Sensor`'s, the array a numpy array: the ``n`` current samples from the noise
        slot on, the block's rows one after the other from the offset.
    """

    def __init__(self, n, noise_rms=0.0, resolution=0.0, seed=0, name="sensors", store=None):
        self.n = int(n)
        self.noise_rms = nonnegative(name, "noise_rms", noise_rms)
        self.resolution = nonnegative(name, "resolution", resolution)
        self._noise = _Noise(self.noise_rms, seed, (self.n,),
                             store=None if store is None else (store[0], store[2], store[3]))
        # the current samples: a view of the model's array (store, a numpy array) or an array of their own
        self._cur = np.zeros(self.n) if store is None else store[0][store[1]:store[1] + self.n]
        self._cur[:] = 0.0

    noise = property(lambda self: self._cur, lambda self, x: self._cur.__setitem__(slice(None), x),
                     doc="the current noise samples")

    def sample(self):
        """Draw the noise of the next sampling instant for every channel."""
        if self.noise_rms > 0.0:
            self.noise = self._noise.next()
        return self.noise

    def read(self, values):
        """Measured values for the true ``values`` with the current noise samples."""
        y = np.asarray(values, float) + self.noise
        r = self.resolution
        return r * np.round(y / r) if r > 0.0 else y

    def get_state(self):
        return {"noise": self.noise.tolist(), **self._noise.get_state()}

    def set_state(self, s):
        self.noise = np.array(s["noise"], float)
        self._noise.set_state(s)
