"""The aircraft that flies: the accelerometer's cycle mean and the
calibration of the model from it. No ROS here. The frames and the angle of
attack are in :mod:`orni_aero.aero.frames`."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


class CycleAverage:
    """The time-weighted mean of a sampled vector over the last ``period``
    seconds (trapezoids, the window's start interpolated): the cycle mean of
    irregular samples. Samples older than the window are forgotten, so each
    sample costs O(samples per period)."""

    def __init__(self):
        self._samples: deque[tuple[float, tuple[float, ...]]] = deque()

    def clear(self) -> None:
        self._samples.clear()

    def add(self, time: float, values: tuple[float, ...]) -> None:
        if self._samples and time <= self._samples[-1][0]:
            self._samples.clear()  # time went back: what came before says nothing now
        self._samples.append((time, values))

    def mean(self, period: float) -> tuple[float, ...] | None:
        """The mean over [latest - period, latest], or None while the samples
        do not reach that far back."""
        samples = self._samples
        start = samples[-1][0] - period if samples else 0.0
        while len(samples) > 2 and samples[1][0] <= start:
            samples.popleft()  # keep one sample at or before the window's start
        if not samples or samples[0][0] > start or period <= 0.0:
            return None
        total = [0.0] * len(samples[0][1])
        (t0, v0) = samples[0]
        for t1, v1 in list(samples)[1:]:
            if t1 <= start:
                t0, v0 = t1, v1
                continue
            if t0 < start:  # interpolate the window's start
                share = (start - t0) / (t1 - t0)
                v0 = tuple(a + share * (b - a) for a, b in zip(v0, v1, strict=True))
                t0 = start
            for i, (a, b) in enumerate(zip(v0, v1, strict=True)):
                total[i] += 0.5 * (a + b) * (t1 - t0)
            t0, v0 = t1, v1
        return tuple(x / period for x in total)


@dataclass(frozen=True)
class CalibrationState:
    """The calibration from flight so far: the lift factor k_L (measured
    over modelled lift) and the body drag area [m^2] that closes the force
    balance (it also absorbs any error of the modelled thrust), from
    ``cycles`` cycle means."""

    lift_factor: float
    drag_area_m2: float
    cycles: int


class Calibration:
    """Recursive least squares, with a forgetting time, of the lift factor
    k_L and the body drag area CdA from cycle means in body axes:

        measured - [T cos a, -T sin a] = k_L*[L sin a, L cos a] + CdA*q*[-cos a, sin a]

    (the wings' modelled wind-axis thrust T and lift L at angle of attack a,
    q = rho*U^2/2). At one angle the two columns are orthogonal, so both are
    told apart from a single cycle; the prior is the model (k_L = 1) and the
    configured drag area."""

    def __init__(self, drag_area_m2: float, time_constant_s: float, weight_n: float):
        self._time_constant = time_constant_s
        self._estimate = [1.0, drag_area_m2]
        # Prior: k_L within 0.5 and CdA within 5 cm^2 (1 sigma); each cycle
        # mean's noise: 2 % of the weight per axis.
        self._covariance = [[0.25, 0.0], [0.0, 2.5e-7]]
        self._noise = (0.02 * weight_n) ** 2
        self.cycles = 0
        #: The calibration so far (read at every flap sample, built per cycle).
        self.state = CalibrationState(1.0, drag_area_m2, 0)

    def update(self, measured: tuple[float, float], thrust: float, lift: float,
               dynamic_pressure: float, angle: float, period: float) -> None:
        """One cycle: measured body-axis mean force (x, z) [N], the wings'
        modelled wind-axis means [N], q [Pa], a [rad], the cycle's period [s]."""
        cos_a, sin_a = math.cos(angle), math.sin(angle)
        forget = math.exp(-period / self._time_constant)
        P = [[v / forget for v in row] for row in self._covariance]
        rows = ((lift * sin_a, -dynamic_pressure * cos_a,
                 measured[0] - thrust * cos_a),
                (lift * cos_a, dynamic_pressure * sin_a,
                 measured[1] + thrust * sin_a))
        x = self._estimate
        for h0, h1, y in rows:  # one scalar update per axis (independent noise)
            ph = (P[0][0] * h0 + P[0][1] * h1, P[1][0] * h0 + P[1][1] * h1)
            innovation = h0 * ph[0] + h1 * ph[1] + self._noise
            gain = (ph[0] / innovation, ph[1] / innovation)
            residual = y - (h0 * x[0] + h1 * x[1])
            x = [x[0] + gain[0] * residual, x[1] + gain[1] * residual]
            P = [[P[i][j] - gain[i] * ph[j] for j in range(2)] for i in range(2)]
        if all(math.isfinite(v) for v in x):
            self._estimate, self._covariance = x, P
            self.cycles += 1
            self.state = CalibrationState(x[0], x[1], self.cycles)
