"""Prescribed shaking (a robot base, a camera mount, a hand-held camera): q(t), v(t) per axis, seeded."""

import numpy as np

ROTATIONAL_AXES = ("roll", "pitch", "yaw")
NOISE_COMPONENTS = 12  # sinusoids summed per axis for band-limited noise


class DisturbanceProfile:
    """q(t), v(t) of each axis: zero, a sinusoid, or seeded band-limited noise.

    Noise is a sum of sinusoids with frequencies drawn uniformly in the pass band and random
    phases, scaled so its RMS equals that of a sinusoid of the same amplitude (A / sqrt 2).
    It is smooth, bounded, exactly reproducible from the seed, and has an analytic velocity.
    """

    def __init__(self, disturbance, axes: tuple[str, ...], seed: int = 0):
        n = len(axes)
        self.axes = tuple(axes)
        k = 1 if disturbance.kind == "sinusoid" else NOISE_COMPONENTS
        self._amplitude = np.zeros((n, k))
        self._omega = np.zeros((n, k))
        self._phase = np.zeros((n, k))
        if disturbance.kind == "none":
            return
        rng = np.random.default_rng([int(seed), int(disturbance.seed)])
        for i, axis in enumerate(self.axes):
            motion = disturbance.axes.get(axis)
            # Draw for every axis, shaken or not, so adding an axis does not reshuffle the others.
            freqs = rng.uniform(disturbance.band[0], disturbance.band[1], NOISE_COMPONENTS)
            phases = rng.uniform(0.0, 2.0 * np.pi, NOISE_COMPONENTS)
            if motion is None:
                continue
            A = np.radians(motion.amplitude) if axis in ROTATIONAL_AXES else motion.amplitude
            if disturbance.kind == "sinusoid":
                self._amplitude[i] = A
                self._omega[i] = 2.0 * np.pi * motion.frequency
                self._phase[i] = np.radians(motion.phase)
            else:
                self._amplitude[i] = A / np.sqrt(NOISE_COMPONENTS)
                self._omega[i] = 2.0 * np.pi * freqs
                self._phase[i] = phases

    def bounds(self) -> dict[str, float]:
        """The most each axis can move from zero (m or rad): its components' amplitudes summed."""
        return {axis: float(np.sum(np.abs(self._amplitude[i]))) for i, axis in enumerate(self.axes)}

    def velocities(self, duration: float, dt: float = 2e-3) -> np.ndarray:
        """[T, n]: the velocity of every axis every `dt` seconds over [0, duration]."""
        ts = np.arange(0.0, duration + 1e-9, dt)
        arg = self._omega[..., None] * ts + self._phase[..., None]  # [n, k, T]
        return np.sum((self._amplitude * self._omega)[..., None] * np.cos(arg), axis=1).T

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        arg = self._omega * t + self._phase
        q = np.sum(self._amplitude * np.sin(arg), axis=1)
        v = np.sum(self._amplitude * self._omega * np.cos(arg), axis=1)
        return q, v
