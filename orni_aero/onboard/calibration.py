# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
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
    ``cycles`` cycle means.

    ``refused`` is None while the fit is physical and consistent, else why it
    is not; a refused fit is never applied (the published lift is the
    model's). ``gated`` counts the cycles the innovation gate set aside,
    ``gated_in_a_row`` those since the last accepted one, ``restarts`` the
    fits started afresh from the prior, one per GATED_RUN_RESTART of them in
    a row (a run that long refuses the fit until a cycle agrees again)."""

    lift_factor: float
    drag_area_m2: float
    cycles: int
    refused: str | None = None
    gated: int = 0
    gated_in_a_row: int = 0
    restarts: int = 0

    @property
    def trusted(self) -> bool:
        """A fit from at least one cycle, within its bounds and consistent."""
        return self.cycles > 0 and self.refused is None


#: The prior of the calibration: k_L within 0.5 and CdA within 5 cm^2
#: (1 sigma), and each cycle mean's noise, 2 % of the weight per axis.
PRIOR_LIFT_FACTOR_SIGMA, PRIOR_DRAG_AREA_SIGMA_M2 = 0.5, 5e-4
CYCLE_NOISE_SHARE = 0.02
#: A fit further than this from the prior (Mahalanobis distance under the
#: prior covariance) is not the aircraft the configuration describes.
MAX_PRIOR_DISTANCE = 3.0
#: This many gated cycles in a row: the fit no longer describes the aircraft
#: (or never did); it starts afresh from the prior.
GATED_RUN_RESTART = 5


class Calibration:
    """Recursive least squares, with a forgetting time, of the lift factor
    k_L and the body drag area CdA from cycle means in body axes:

        measured - [T cos a, -T sin a] = k_L*[L sin a, L cos a] + CdA*q*[-cos a, sin a]

    (the wings' modelled wind-axis thrust T and lift L at angle of attack a,
    q = rho*U^2/2). At one angle the two columns are orthogonal, so both are
    told apart from a single cycle; the prior is the model (k_L = 1) and the
    configured drag area.

    What makes it trustworthy: each cycle's innovation (the measurement
    against the fit's prediction, on its predicted spread) beyond
    ``gate_sigmas`` is set aside, not fitted (a bump, a bad cycle); a run of
    GATED_RUN_RESTART of them restarts the fit from the prior; and the fit is
    refused (``state.refused``) while k_L lies outside ``lift_factor_range``,
    the drag area is negative, or the fit is more than MAX_PRIOR_DISTANCE
    sigmas from the prior: an accelerometer upside down, with gravity taken
    out, dead or pure noise gives such fits, never a published number."""

    def __init__(self, drag_area_m2: float, time_constant_s: float, weight_n: float,
                 lift_factor_range: tuple[float, float] = (0.5, 2.0),
                 gate_sigmas: float = 4.0):
        self._time_constant = time_constant_s
        self._prior = (1.0, drag_area_m2)
        self._prior_covariance = [[PRIOR_LIFT_FACTOR_SIGMA**2, 0.0],
                                  [0.0, PRIOR_DRAG_AREA_SIGMA_M2**2]]
        self.weight_n = weight_n
        self._noise = (CYCLE_NOISE_SHARE * weight_n) ** 2
        self._range = lift_factor_range
        self._gate = gate_sigmas
        self._restart()
        self.cycles = self.gated = self.restarts = 0
        self._gated_in_a_row = 0
        #: The calibration so far (read at every flap sample, built per cycle).
        self.state = CalibrationState(1.0, drag_area_m2, 0)

    def _restart(self) -> None:
        self._estimate = list(self._prior)
        self._covariance = [row[:] for row in self._prior_covariance]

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
        if not self._consistent(rows, x, P):
            self.gated += 1
            self._gated_in_a_row += 1
            if self._gated_in_a_row % GATED_RUN_RESTART == 0:
                self._restart()
                self.restarts += 1
            self.state = self._state()
            return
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
            self._gated_in_a_row = 0
        self.state = self._state()

    def _consistent(self, rows, x, P) -> bool:
        """Each axis's residual within the gate of its predicted spread
        (sqrt(h P h' + noise)). The first cycles pass through a wide gate (the
        prior is uncertain), later ones through the fit's own."""
        for h0, h1, y in rows:
            spread = (h0 * (P[0][0] * h0 + P[0][1] * h1) + h1 * (P[1][0] * h0 + P[1][1] * h1)
                      + self._noise)
            residual = y - (h0 * x[0] + h1 * x[1])
            if not (math.isfinite(residual) and abs(residual) <= self._gate * math.sqrt(spread)):
                return False
        return True

    def _state(self) -> CalibrationState:
        lift_factor, drag_area = self._estimate
        return CalibrationState(lift_factor, drag_area, self.cycles, self._refusal(),
                                self.gated, self._gated_in_a_row, self.restarts)

    def _refusal(self) -> str | None:
        """Why the fit is not physical, or not the configured aircraft."""
        if self._gated_in_a_row >= GATED_RUN_RESTART:
            return (f"the latest {self._gated_in_a_row} cycles of the accelerometer disagree "
                    f"with the fit and the model by more than calibration.gate_sigmas (an "
                    "accelerometer upside down, with gravity taken out, dead or noise?)")
        if not self.cycles:
            return None
        lift_factor, drag_area = self._estimate
        low, high = self._range
        if not low <= lift_factor <= high:
            return (f"lift factor {lift_factor:.3g} outside calibration.lift_factor_range "
                    f"[{low:g}, {high:g}] (an accelerometer upside down, with gravity taken "
                    "out, or dead?)")
        if drag_area < 0.0:
            return (f"drag area {1e4 * drag_area:.3g} cm^2 is negative (a noisy or "
                    "misaligned accelerometer?)")
        distance = math.hypot((lift_factor - self._prior[0]) / PRIOR_LIFT_FACTOR_SIGMA,
                              (drag_area - self._prior[1]) / PRIOR_DRAG_AREA_SIGMA_M2)
        if distance > MAX_PRIOR_DISTANCE:
            return (f"the fit is {distance:.1f} sigma from the configured aircraft (lift "
                    f"factor 1, drag area {1e4 * self._prior[1]:.3g} cm^2): check "
                    "body.drag_area_m2 and the accelerometer")
        return None
