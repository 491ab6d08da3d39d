"""A PID on a vector of independent axes, with conditional-integration anti-windup.

u = kp e + ki I - kd y_dot_filtered, with I the integrated error e (the derivative acts on the
measurement y, so a setpoint step does not kick). Anti-windup is conditional integration plus
a clamp: on an axis whose output the next stage reports saturated in the direction the error
pushes (saturation sign s with s e > 0), I is frozen; and |ki I| never exceeds max_integral.
Freezing keeps I from growing while the actuator cannot follow; the clamp bounds what it holds,
so the overshoot after any saturation is bounded by max_integral / kp in error units.
"""

from __future__ import annotations

import numpy as np


class VectorPID:
    """Independent PID loops on the axes of a vector (all arrays are (n,))."""

    def __init__(
        self,
        kp: np.ndarray,
        ki: np.ndarray,
        kd: np.ndarray,
        max_integral: np.ndarray,
        derivative_time_constant_s: float,
    ) -> None:
        self._kp = np.asarray(kp, dtype=float)
        self._ki = np.asarray(ki, dtype=float)
        self._kd = np.asarray(kd, dtype=float)
        self._max_integral = np.asarray(max_integral, dtype=float)
        self._tau_s = float(derivative_time_constant_s)
        # The bound on the integrated error itself, |I| <= max_integral / ki (0 where ki = 0).
        safe_ki = np.where(self._ki > 0.0, self._ki, 1.0)
        self._integral_limit = np.where(self._ki > 0.0, self._max_integral / safe_ki, 0.0)
        self._integral = np.zeros_like(self._kp)
        self._previous: np.ndarray | None = None
        self._derivative = np.zeros_like(self._kp)

    @property
    def integral_term(self) -> np.ndarray:
        """The integral contribution ki * I (a copy), output units."""
        return self._ki * self._integral

    def update(
        self,
        error: np.ndarray,
        measurement: np.ndarray,
        dt_s: float,
        saturation: np.ndarray | None = None,
    ) -> np.ndarray:
        """Output for this error (setpoint - measurement) after dt_s seconds.

        saturation: per axis +1 / -1 when the next stage could not deliver a positive /
        negative output last time (0 otherwise); None means nothing saturated.
        """
        error = np.asarray(error, dtype=float)
        measurement = np.asarray(measurement, dtype=float)
        if dt_s > 0.0:
            step = error * dt_s
            if saturation is not None:
                step = np.where(saturation * error > 0.0, 0.0, step)
            limit = self._integral_limit
            self._integral = np.minimum(np.maximum(self._integral + step, -limit), limit)
            if self._previous is not None:
                raw = (measurement - self._previous) / dt_s
                alpha = dt_s / (self._tau_s + dt_s)
                self._derivative = self._derivative + alpha * (raw - self._derivative)
            self._previous = measurement.copy()
        return self._kp * error + self._ki * self._integral - self._kd * self._derivative

    def reset(self) -> None:
        """Clear the integrator and the derivative's memory."""
        self._integral = np.zeros_like(self._kp)
        self._previous = None
        self._derivative = np.zeros_like(self._kp)
