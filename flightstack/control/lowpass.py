"""The second-order low-pass filter Q(s) of paper 003 (eq. 18), discretised (ERRATA: eq. 31).

    Q(s) = (tau_1 s + tau_2) / (s^2 + tau_1 s + tau_2),   tau_1 = 30, tau_2 = 5 (§4)

Unit DC gain; at high frequency |Q| ~ tau_1 / omega, about -20 dB at 50 Hz, the paper's
design requirement. ERRATA: the printed eq. 31 is not a discretisation of Q(s) (its
numerator sums to zero: DC gain 0, and its poles are complex where Q's are real), so it
would wash out the very compensation it should pass. Here: the bilinear (Tustin) transform
at the loop's period dt, which keeps the DC gain exactly and maps Q(inf) = 0 to the
Nyquist frequency, as a direct-form-II-transposed biquad per channel.
"""

from __future__ import annotations

import numpy as np


def tustin_coefficients(tau_1: float, tau_2: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of Q(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2), s = (2/dt)(1 - z^-1)/(1 + z^-1)."""
    k = 2.0 / dt
    a0 = k * k + tau_1 * k + tau_2
    b = np.array([tau_1 * k + tau_2, 2.0 * tau_2, tau_2 - tau_1 * k]) / a0
    a = np.array([1.0, (2.0 * tau_2 - 2.0 * k * k) / a0, (k * k - tau_1 * k + tau_2) / a0])
    return b, a


def frequency_response(b: np.ndarray, a: np.ndarray, f_hz: float, dt: float) -> complex:
    z = np.exp(-1j * 2.0 * np.pi * f_hz * dt)  # z^-1
    return complex((b[0] + b[1] * z + b[2] * z * z) / (a[0] + a[1] * z + a[2] * z * z))


class SecondOrderLowPass:
    """Q(z) on a vector of channels; starts at rest at the first input (no transient)."""

    def __init__(self, tau_1: float, tau_2: float, dt: float, channels: int = 3):
        self.b, self.a = tustin_coefficients(tau_1, tau_2, dt)
        self._s = np.zeros((2, channels))
        self._started = False

    def reset(self) -> None:
        self._started = False

    def step(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        b, a = self.b, self.a
        if not self._started:  # the steady state of a constant input x: y = x
            self._s[1] = (b[2] - a[2]) * x
            self._s[0] = (b[1] - a[1]) * x + self._s[1]
            self._started = True
        y = b[0] * x + self._s[0]
        self._s[0] = b[1] * x - a[1] * y + self._s[1]
        self._s[1] = b[2] * x - a[2] * y
        return y
