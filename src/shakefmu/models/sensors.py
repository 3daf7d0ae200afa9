"""Sensor realism: seeded white measurement noise and optional quantization."""
import numpy as np

from .checks import nonnegative

#: sensor noise of the shipped tables (RMS, white at the plant rate): displacement [m], acceleration [m/s2]
NOISE_X, NOISE_A = 2.0e-6, 0.01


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
    """

    def __init__(self, noise_rms=0.0, resolution=0.0, seed=0, name="sensor"):
        self.noise_rms = nonnegative(name, "noise_rms", noise_rms)
        self.resolution = nonnegative(name, "resolution", resolution)
        self.rng = np.random.Generator(np.random.PCG64(int(seed)))
        self.noise = 0.0

    def sample(self):
        """Draw the noise of the next sample (call once per sampling instant)."""
        if self.noise_rms > 0.0:
            self.noise = self.noise_rms * float(self.rng.standard_normal())
        return self.noise

    def read(self, value):
        """Measured value for the true ``value`` with the current noise sample."""
        y = value + self.noise
        r = self.resolution
        if r > 0.0:
            y = r * round(y / r)
        return y

    def get_state(self):
        return {"noise": self.noise, "rng": self.rng.bit_generator.state}

    def set_state(self, s):
        self.noise = float(s["noise"])
        self.rng.bit_generator.state = s["rng"]


class SensorBank:
    """``n`` like transducers drawn together: seeded white noise and optional quantization per channel.

    Parameters
    ----------
    n : number of channels
    noise_rms, resolution, seed, name : as :class:`Sensor` (one value for all channels)
    """

    def __init__(self, n, noise_rms=0.0, resolution=0.0, seed=0, name="sensors"):
        self.n = int(n)
        self.noise_rms = nonnegative(name, "noise_rms", noise_rms)
        self.resolution = nonnegative(name, "resolution", resolution)
        self.rng = np.random.Generator(np.random.PCG64(int(seed)))
        self.noise = np.zeros(self.n)

    def sample(self):
        """Draw the noise of the next sampling instant for every channel."""
        if self.noise_rms > 0.0:
            self.noise = self.noise_rms * self.rng.standard_normal(self.n)
        return self.noise

    def read(self, values):
        """Measured values for the true ``values`` with the current noise samples."""
        y = np.asarray(values, float) + self.noise
        r = self.resolution
        return r * np.round(y / r) if r > 0.0 else y

    def get_state(self):
        return {"noise": self.noise.tolist(), "rng": self.rng.bit_generator.state}

    def set_state(self, s):
        self.noise = np.array(s["noise"], float)
        self.rng.bit_generator.state = s["rng"]
