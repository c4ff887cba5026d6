"""Rhythm of a recorded episode: the dominant period of each signal, estimated from its spectrum."""

from __future__ import annotations

import numpy as np


def dominant_period(signal: np.ndarray, dt: float) -> dict[str, float | None]:
    """The strongest non-constant component of a 1-D signal sampled every `dt` seconds.

    Returns:
      `period_seconds` and `period_steps` of the highest peak of the power spectrum (DC removed, Hann window),
      `frequency_hz`, and `power_fraction`: that peak's share of the total power (near 1 for a clean rhythm,
      small for noise). All None for a constant signal or one shorter than 4 samples.
    """
    signal = np.asarray(signal, dtype=np.float64)
    if signal.size < 4 or np.allclose(signal, signal.mean()):
        return {"period_seconds": None, "period_steps": None, "frequency_hz": None, "power_fraction": None}
    centered = (signal - signal.mean()) * np.hanning(signal.size)
    power = np.abs(np.fft.rfft(centered)) ** 2
    frequencies = np.fft.rfftfreq(signal.size, dt)
    peak = 1 + int(np.argmax(power[1:]))
    # Refine the peak between bins with a parabola through its neighbours (log power).
    offset = 0.0
    if 1 < peak < power.size - 1:
        a, b, c = np.log(power[peak - 1 : peak + 2] + 1e-300)
        denominator = a - 2 * b + c
        offset = 0.5 * (a - c) / denominator if denominator != 0 else 0.0
    frequency = (peak + offset) * frequencies[1]
    return {
        "period_seconds": float(1.0 / frequency),
        "period_steps": float(1.0 / (frequency * dt)),
        "frequency_hz": float(frequency),
        "power_fraction": float(power[peak] / power[1:].sum()),
    }
