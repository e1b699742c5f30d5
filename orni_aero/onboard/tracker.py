# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Online tracking of the flapping from timestamped flap-angle samples.

The flap angle is modelled as a periodic stroke about a mean dihedral m:
``beta = m + A*(sin(theta) + sum_k (c_k*sin(k*theta) + d_k*cos(k*theta)))``,
``dtheta/dt = w``, for k = 2 .. 1 + ``harmonics`` (the prescribed motion of
Eq. 1 with the harmonics a crank-rocker or four-bar drive adds; none with
``harmonics`` = 0). theta is the fundamental's phase; the harmonics are
relative to its amplitude, so that the waveform, a property of the drive's
linkage, keeps its shape when the amplitude changes. Each sample costs the
same, whatever the history:

* **acquiring**: turning points, found with a hysteresis of the minimum
  amplitude, give a first half-period frequency; a least-squares fit of the
  stroke over the samples since (once, at hand-over, on a buffer bounded in
  time), cleared of outliers, turns it into a mean, amplitude, phase,
  frequency and harmonics, or is refused where it does not describe the
  samples (a spike, a stroke beyond +-90 deg);
* **tracking**: the filter runs from that fit, the harmonics held at the
  fit's; once the buffer spans 1.5 periods, a second fit re-seeds it;
* **locked**: an extended Kalman filter on (m, A, theta, w, wdot) uses each
  sample at its own time stamp (so irregular sampling costs nothing), with
  the harmonics in its measurement model. The harmonic coefficients follow
  the residual by a running Fourier average, from the lock fit's values, of
  all samples since lock up to a window of HARMONIC_AVERAGE_CYCLES periods
  (they change slowly, and the flight's thrust is sensitive to them). The frequency
  rate wdot is a state, so a steady ramp is followed without lag; a white
  jerk of the configured size lets the rate itself change. Lock is lost (and
  acquisition starts anew) when the residual's running RMS is clearly above
  the sensor noise;
* **gliding**: no turning point seen for 1.5 periods of the slowest tracked
  flapping (a gap in the samples counts for a quarter period at most: a turn
  may hide in it), or an amplitude under the minimum: the wing holds still at
  the measured dihedral.

Samples are rejected (and counted) when not finite, beyond +-90 deg, when
their time stamp does not advance (by up to ``max_gap_s`` backwards), or,
while the filter runs, when they lie more than ``gate_sigmas`` from what it
predicts. A gap, a jump of the time stamps by more than ``max_gap_s`` either
way, rejections for a quarter of a period in a row, or a filter state that
is no longer finite restart acquisition.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import numpy as np

TWO_PI = 2.0 * math.pi
#: No flap hinge turns further: a sample beyond is not a flap angle.
MAX_FLAP_ANGLE = 0.5 * math.pi
#: How fast mean and amplitude may wander, as a share of the minimum amplitude
#: per sqrt(second).
AMPLITUDE_WANDER_FRACTION = 0.1
#: The flap frequency at which the jerk noise is frequency_rate_hz_per_s.
REFERENCE_FREQUENCY_HZ = 4.0
#: Time constant [s] of the average that gives the dihedral while gliding.
GLIDE_AVERAGE_S = 0.2
#: The most of a period one gap between samples adds to the time without a
#: turning point: a turn missed in a gap is no sign that the wing stopped.
GAP_QUIET_PERIODS = 0.25
#: The acquisition buffer holds this many periods of the slowest tracked
#: flapping (by time, whatever the sample rate): the hand-over fit needs up
#: to about 1.5 of them, the lock fit 1.5 of the tracked flapping.
ACQUISITION_BUFFER_PERIODS = 2.0
#: Flapping at the ends of the tracked range must lock: the period the turning
#: points give may be off by this share, and a fit's frequency by this one
#: (the filter keeps the frequency within the range).
TURN_PERIOD_MARGIN = 0.2
FREQUENCY_RANGE_MARGIN = 0.05
#: The fits use at most this many samples (evenly thinned beyond).
FIT_SAMPLES = 2000
#: 1-sigma relative frequency error and frequency-rate error [Hz/s] assumed
#: for the hand-over fit.
FIT_FREQUENCY_SIGMA = 0.015
FIT_RATE_SIGMA_HZ_PER_S = 0.1
#: Relative frequencies tried by the hand-over fit around the half-period guess
#: (a sinusoid) or the whole-period guess (with harmonics: narrower, as a
#: whole period between like turns is not biased by the stroke's shape, and
#: half the frequency, whose harmonics could also describe the stroke, must
#: stay out), and by the lock fit around the filter's frequency.
FIT_FREQUENCIES = np.linspace(0.7, 1.3, 31)
HARMONIC_FIT_FREQUENCIES = np.linspace(0.85, 1.15, 31)
LOCK_FIT_FREQUENCIES = np.linspace(0.95, 1.05, 21)
#: Lock is lost when the residual RMS exceeds this many sensor-noise sigmas, or
#: this share of the amplitude, whichever is larger; a fit is refused above
#: the same noise factor or a tighter share (a fit that reaches back into a
#: glide, or over a spike, describes no stroke).
LOCK_LOSS_NOISE_FACTOR = 4.0
LOCK_LOSS_AMPLITUDE_FRACTION = 0.2
FIT_RESIDUAL_AMPLITUDE_FRACTION = 0.1
#: Periods of samples the lock fit needs, and the accuracy assumed for it.
LOCK_FIT_CYCLES = 1.5
LOCK_FIT_FREQUENCY_SIGMA = 0.003
#: Time constant, in periods, of the running Fourier average that follows
#: the harmonic coefficients (a coefficient's noise falls as its square root:
#: at 12, about 0.0007 of the amplitude at 0.5 deg noise, 200 Hz, 4 Hz).
HARMONIC_AVERAGE_CYCLES = 12.0
#: Rejections in a row, as a share of a period, that restart acquisition; and
#: the share of samples rejected over about a period that does too (a spike
#: now and then is noise; a stroke the filter no longer describes is gated
#: at the same phase every period, and gated samples cannot correct it).
GATED_RUN_CYCLES = 0.25
GATED_SHARE_LIMIT = 0.05


def diagonal(values) -> list[list[float]]:
    """A diagonal matrix as a list of rows."""
    return [[v if i == j else 0.0 for j in range(len(values))] for i, v in enumerate(values)]


def symmetric(p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44):
    """The symmetric 5 x 5 matrix of this upper triangle, as a list of rows."""
    return [[p00, p01, p02, p03, p04], [p01, p11, p12, p13, p14], [p02, p12, p22, p23, p24],
            [p03, p13, p23, p33, p34], [p04, p14, p24, p34, p44]]


@dataclass(frozen=True)
class StrokeFit:
    """A least-squares stroke over a window, referred to its latest sample:
    mean, amplitude and phase of the fundamental [rad], w [rad/s], the
    harmonic coefficients (c_2, d_2, c_3, d_3, ...) relative to the amplitude
    and in the fundamental's phase, the RMS residual [rad], and the number of
    samples it rests on."""

    mean: float
    amplitude: float
    phase: float
    omega: float
    harmonics: tuple[float, ...]
    rms: float
    samples: int

    def reach(self) -> float:
        """The largest |angle| the stroke can reach [rad] (a bound)."""
        return abs(self.mean) + self.amplitude * (1.0 + sum(
            math.hypot(c, d) for c, d in zip(self.harmonics[0::2], self.harmonics[1::2],
                                             strict=True)))


def fit_stroke(times: np.ndarray, angles: np.ndarray, omega_guess: float,
               grid: np.ndarray = FIT_FREQUENCIES, omega_rate: float = 0.0,
               harmonics: int = 0, outlier_sigmas: float = 6.0,
               noise: float = 0.0, search_harmonics: int | None = None) -> StrokeFit:
    """Least-squares fit of m + sum_k (a_k*sin(k*psi) + b_k*cos(k*psi)),
    k = 1 .. 1 + harmonics, psi = w*t + wdot*t^2/2 with t from the latest
    sample and wdot given (0: a steady stroke). w is searched over a grid
    (``grid`` times the guess), refined by a parabola through the residuals
    at the best three, with ``search_harmonics`` harmonics (default: all; on
    a window of about one period, harmonics would let a wrong frequency fit
    as well as the right one). Samples further than ``outlier_sigmas``
    robust sigmas (at least ``noise``) from the first fit are dropped, and
    the fit made again."""
    if times.size > FIT_SAMPLES:  # thin evenly: the fit's cost stays bounded
        stride = -(-times.size // FIT_SAMPLES)
        times, angles = times[::-stride][::-1], angles[::-stride][::-1]
    t = times - times[-1]  # phase referred to the latest sample
    chirp = 0.5 * omega_rate * t * t
    orders = np.arange(1, harmonics + 2)
    searched = orders[:(harmonics if search_harmonics is None else search_harmonics) + 1]

    def solve(omegas, t, chirp, angles, orders=orders):
        wt = (np.outer(omegas, t) + chirp)[:, None, :] * orders[None, :, None]
        basis = np.concatenate([np.ones_like(wt[:, :1]), np.sin(wt), np.cos(wt)], axis=1)
        normal = basis @ basis.transpose(0, 2, 1)
        rhs = basis @ angles
        coefficients = np.linalg.solve(normal, rhs[..., None])[..., 0]
        residual = angles - np.einsum("kj,kjn->kn", coefficients, basis)
        return coefficients, residual

    def best(t, chirp, angles):
        omegas = omega_guess * grid
        _, residual = solve(omegas, t, chirp, angles, searched)
        cost = np.sum(residual**2, axis=1)
        i = int(np.clip(np.argmin(cost), 1, omegas.size - 2))
        c0, c1, c2 = cost[i - 1:i + 2]
        curvature = c0 - 2 * c1 + c2
        shift = 0.5 * (c0 - c2) / curvature if curvature > 0 else 0.0
        omega = omegas[i] + np.clip(shift, -1, 1) * (omegas[1] - omegas[0])
        coefficients, residual = solve(np.array([omega]), t, chirp, angles)
        return omega, coefficients[0], residual[0]

    omega, coefficients, residual = best(t, chirp, angles)
    scale = max(noise, 1.4826 * float(np.median(np.abs(residual))))
    inlier = np.abs(residual) <= outlier_sigmas * scale
    if not inlier.all() and np.count_nonzero(inlier) >= 4 * orders.size + 1:
        omega, coefficients, residual = best(t[inlier], chirp[inlier], angles[inlier])
    amplitude = math.hypot(coefficients[1], coefficients[1 + orders.size])
    n = orders.size
    m, sines, cosines = coefficients[0], coefficients[1:1 + n], coefficients[1 + n:]
    phase = math.atan2(cosines[0], sines[0])  # a*sin(psi) + b*cos(psi) = A*sin(psi + phase)
    # The harmonics referred to the fundamental's phase theta = psi + phase,
    # and to its amplitude A:
    # a*sin(k*psi) + b*cos(k*psi) = A*(c*sin(k*theta) + d*cos(k*theta)).
    referred = []
    scale = 1.0 / amplitude if amplitude > 0.0 else 0.0
    for k, a, b in zip(orders[1:], sines[1:], cosines[1:], strict=True):
        cos_k, sin_k = math.cos(k * phase), math.sin(k * phase)
        referred += [(a * cos_k + b * sin_k) * scale, (b * cos_k - a * sin_k) * scale]
    return StrokeFit(float(m), amplitude, phase % TWO_PI, float(omega),
                     tuple(float(x) for x in referred), float(np.sqrt(np.mean(residual**2))),
                     int(residual.size))


def samples_a_cycle(harmonics: int) -> int:
    """The flap samples a cycle the tracker needs: it fits the fundamental
    and ``harmonics`` harmonics, and the highest, k = 1 + harmonics, needs
    2k samples a cycle (Nyquist; at 2k it still locks, test_estimator).
    The flap-rate diagnostics, a replay's refusals and ``inspect`` use it."""
    return 2 * (1 + harmonics)


class TrackerState(Enum):
    ACQUIRING = "acquiring"
    TRACKING = "tracking"  # filter running, frequency not yet certain enough
    LOCKED = "locked"
    GLIDING = "gliding"


@dataclass(frozen=True)
class TrackerSettings:
    """SI settings (see the ``tracker`` section of the configuration)."""

    angle_noise: float = math.radians(0.5)
    min_amplitude: float = math.radians(3.0)
    min_frequency_hz: float = 0.5
    max_frequency_hz: float = 20.0
    frequency_rate_hz_per_s: float = 0.07
    max_gap_s: float = 0.25
    harmonics: int = 3
    gate_sigmas: float = 6.0


@dataclass(slots=True)
class FlapEstimate:
    """The tracked flapping at the time of the latest sample.

    ``flap_angle``, ``flap_rate``, ``flap_accel`` are the filtered beta and its
    first two time derivatives [rad, rad/s, rad/s^2]; ``phase`` is the
    fundamental's phase theta in [0, 2*pi), ``amplitude`` its amplitude A,
    ``harmonics`` the relative coefficients (c_2, d_2, c_3, d_3, ...) of
    beta = mean_angle + A*(sin(theta) + sum_k (c_k*sin(k*theta) + d_k*cos(k*theta))).
    """

    time: float
    state: TrackerState
    mean_angle: float
    amplitude: float
    frequency_hz: float
    phase: float
    flap_angle: float
    flap_rate: float
    flap_accel: float
    frequency_sigma_hz: float
    frequency_rate_hz_per_s: float = 0.0
    harmonics: tuple[float, ...] = ()
    frequency_rate_sigma_hz_per_s: float = math.inf
    #: 1-sigma noise of each relative harmonic coefficient [-].
    harmonic_sigma: float = math.inf

    def stroke_harmonics(self) -> tuple[tuple[int, float, float], ...]:
        """The harmonics as the model takes them: (k, h_k, p_k [rad])."""
        return stroke_harmonics(self.harmonics)


def stroke_harmonics(coefficients) -> tuple[tuple[int, float, float], ...]:
    """Relative coefficients (c_2, d_2, c_3, d_3, ...) as the model's
    harmonics (k, h_k, p_k [rad]): c*sin(k*theta) + d*cos(k*theta) =
    h_k*sin(k*theta + p_k)."""
    return tuple((k, math.hypot(c, d), math.atan2(d, c))
                 for k, c, d in zip(range(2, 2 + len(coefficients) // 2),
                                    coefficients[0::2], coefficients[1::2], strict=True))


def harmonic_terms(harmonics: list[float], sin_1: float, cos_1: float):
    """S = sum_k (c_k*sin(k*theta) + d_k*cos(k*theta)) and its first and second
    derivatives in theta, from sin(theta) and cos(theta) (angle-addition
    recurrence: no more trigonometric calls)."""
    value = slope = curvature = 0.0
    sin_k, cos_k = sin_1, cos_1
    for i in range(0, len(harmonics), 2):
        k = i // 2 + 2
        sin_k, cos_k = sin_k * cos_1 + cos_k * sin_1, cos_k * cos_1 - sin_k * sin_1
        c, d = harmonics[i], harmonics[i + 1]
        term = c * sin_k + d * cos_k
        value += term
        slope += k * (c * cos_k - d * sin_k)
        curvature -= k * k * term
    return value, slope, curvature


class FlapTracker:
    """Tracks the mean, the fundamental's amplitude, frequency and phase, and
    the harmonics of the flap angle."""

    def __init__(self, settings: TrackerSettings | None = None):
        self.settings = settings or TrackerSettings()
        self.rejected_samples = 0
        self.restarts = 0
        self._last_time: float | None = None
        self._last_angle = 0.0
        self._last_dt = 0.0
        self._glide_angle = 0.0
        self._buffer_s = ACQUISITION_BUFFER_PERIODS / self.settings.min_frequency_hz
        self._reset()

    # -- state ----------------------------------------------------------------

    def _reset(self, forget_flapping: bool = True) -> None:
        """Back to acquisition. After a lost lock (``forget_flapping`` False)
        the last turning point and frequency are kept, so that a wing that has
        stopped is called gliding after 1.5 of its periods, not of the slowest."""
        self.state = TrackerState.ACQUIRING
        if forget_flapping:
            # Turning-point search: the running extreme and its direction.
            self._extreme_angle: float | None = None
            self._extreme_time = 0.0
            self._rising = True
            self._quiet_s = 0.0  # time seen without a turning point
            self._seen_since_extreme = 0.0  # time seen since the running extreme
            self._last_frequency_hz: float | None = None
        self._turns: list[tuple[float, float]] = []  # last turns; older ones belong
        # to an old fit (after a lost lock)
        self._recent: deque[tuple[float, float]] = deque()
        self._x = [0.0] * 5  # m, A, theta, w, wdot
        self._P = diagonal([1.0] * 5)
        self._h = [0.0] * (2 * self.settings.harmonics)  # c_2, d_2, c_3, d_3, ...
        self._gated_since: float | None = None
        self._gated_share = 0.0

    def _remember(self, time: float, angle: float) -> None:
        """Buffer a sample for the fits, forgetting what is older than the
        buffer's span."""
        recent = self._recent
        recent.append((time, angle))
        while time - recent[0][0] > self._buffer_s:
            recent.popleft()

    def _fit(self, window: np.ndarray, omega_guess: float, grid: np.ndarray,
             omega_rate: float = 0.0, search_harmonics: int | None = None) -> StrokeFit | None:
        """A fit over the window, or None where it does not describe a
        flapping wing: under the minimum amplitude, beyond +-90 deg, outside
        the tracked frequencies, a residual clearly above the noise, or
        samples too sparse to fit at all."""
        s = self.settings
        try:
            fit = fit_stroke(window[:, 0], window[:, 1], omega_guess, grid, omega_rate,
                             s.harmonics, s.gate_sigmas, s.angle_noise, search_harmonics)
        except np.linalg.LinAlgError:
            # Too few samples a cycle for the harmonics: at some frequency of
            # the search they alias onto each other (a singular fit).
            return None
        limit = max(LOCK_LOSS_NOISE_FACTOR * s.angle_noise,
                    FIT_RESIDUAL_AMPLITUDE_FRACTION * fit.amplitude)
        low, high = (TWO_PI * s.min_frequency_hz * (1.0 - FREQUENCY_RANGE_MARGIN),
                     TWO_PI * s.max_frequency_hz * (1.0 + FREQUENCY_RANGE_MARGIN))
        plausible = (fit.amplitude >= s.min_amplitude and fit.reach() <= MAX_FLAP_ANGLE
                     and low <= fit.omega <= high and fit.rms <= limit)
        return fit if plausible else None

    def _turns_needed(self) -> int:
        """Turning points that give the first frequency: a max and a min (half
        a period) for a sinusoid; with harmonics two alike (a whole period),
        as a stroke's down- and upstroke may differ by a quarter."""
        return 3 if self.settings.harmonics else 2

    def _first_period(self) -> tuple[float, float]:
        """The period the turning points give, and the time the hand-over
        fit starts from (before the first of them)."""
        t1, t_last = self._turns[0][0], self._turns[-1][0]
        if self.settings.harmonics:
            period = t_last - t1
            return period, t1 - 0.25 * period
        period = 2.0 * (t_last - t1)
        return period, t1 - 0.5 * period

    def _start_filter(self) -> bool:
        """Hand over to the Kalman filter, seeded by a fit over the samples
        since before the first of the turning points. False (and the oldest
        turn dropped) where the fit is refused."""
        period, since = self._first_period()
        kept = [sample for sample in self._recent if sample[0] >= since]
        grid = HARMONIC_FIT_FREQUENCIES if self.settings.harmonics else FIT_FREQUENCIES
        fit = self._fit(np.array(kept), TWO_PI / period, grid)
        if fit is None:
            del self._turns[0]
            return False
        s = self.settings
        self._x = [fit.mean, fit.amplitude, fit.phase, fit.omega, 0.0]
        self._h = list(fit.harmonics)  # held until lock, then averaged
        self._harmonic_samples = fit.samples
        # The fit over about one cycle is good to ~1.5 % in frequency and ~2 deg
        # in phase (on synthetic flights); the frequency rate starts near zero.
        # A looser start lets the first updates wander.
        self._P = diagonal([(2 * s.angle_noise) ** 2, (0.02 * fit.amplitude) ** 2,
                            math.radians(3.0) ** 2, (FIT_FREQUENCY_SIGMA * fit.omega) ** 2,
                            (TWO_PI * FIT_RATE_SIGMA_HZ_PER_S) ** 2])
        self.state = TrackerState.TRACKING
        self._recent = deque(kept)
        self._gated_since = None
        return True

    def _lock_fit(self) -> None:
        """Re-seed the filter from a fit over the 1.5 periods buffered since
        hand-over, and lock; or start acquisition anew where it is refused."""
        # The filter's frequency rate, so that a ramp does not bias the fit, but
        # only where it is significant: a noisy rate would bias a steady fit.
        ramping = abs(self._x[4]) > 3.0 * math.sqrt(self._P[4][4])
        omega_rate = self._x[4] if ramping else 0.0
        fit = self._fit(np.array(self._recent), self._x[3], LOCK_FIT_FREQUENCIES, omega_rate)
        if fit is None:
            self.restarts += 1
            self._reset(forget_flapping=False)
            return
        s = self.settings
        # The rate's uncertainty: the filter's own while ramping, else about
        # its steady-state value (half the jerk rate; a looser start lets the
        # rate wander in the first cycle after lock).
        rate_variance = (self._P[4][4] if ramping
                         else (0.5 * TWO_PI * self._jerk_rate(fit.omega)) ** 2)
        self._x = [fit.mean, fit.amplitude, fit.phase, fit.omega, omega_rate]
        self._h = list(fit.harmonics)
        self._harmonic_samples = fit.samples  # what the running average starts from
        self._residual_ms = s.angle_noise**2
        self._gated_share = 0.0
        self._P = diagonal([s.angle_noise**2, (0.01 * fit.amplitude) ** 2,
                            math.radians(1.0) ** 2,
                            (LOCK_FIT_FREQUENCY_SIGMA * fit.omega) ** 2, rate_variance])
        self._recent.clear()
        self.state = TrackerState.LOCKED

    # -- one sample ---------------------------------------------------------------

    def update(self, time: float, angle: float) -> FlapEstimate | None:
        """Take one sample (time [s], flap angle [rad]).

        Returns the estimate at the sample's time, or None when the sample
        is rejected (counted in ``rejected_samples``): not finite, beyond
        +-90 deg, a time stamp that does not advance, or implausibly far from
        the tracked stroke."""
        if not (math.isfinite(time) and math.isfinite(angle)) or abs(angle) > MAX_FLAP_ANGLE:
            self.rejected_samples += 1
            return None
        if self._last_time is not None:
            dt = time - self._last_time
            if -self.settings.max_gap_s <= dt <= 0.0:  # a duplicate or stray stamp
                self.rejected_samples += 1
                return None
            if abs(dt) > self.settings.max_gap_s:
                # A gap, or a jump of the time base either way (a clock glitch,
                # a replay restarting): what came before says nothing now.
                self.restarts += 1
                self._reset()
                dt = 0.0
        else:
            dt = 0.0
        if self.state in (TrackerState.TRACKING, TrackerState.LOCKED) and dt > 0.0:
            if not self._filter(time, dt, angle):
                self._last_time = time  # the prediction moved on to this time
                self.rejected_samples += 1
                return None
        self._last_time, self._last_angle, self._last_dt = time, angle, dt
        self._find_turns(time, angle)
        if self.state is not TrackerState.LOCKED:
            self._remember(time, angle)
        if self.state in (TrackerState.ACQUIRING, TrackerState.GLIDING):
            if len(self._turns) >= self._turns_needed() and self._turns_are_flapping():
                self._start_filter()
        elif (self.state is TrackerState.TRACKING and self._recent
              and (time - self._recent[0][0]) * self._x[3] >= TWO_PI * LOCK_FIT_CYCLES):
            self._lock_fit()
        self._check_glide()
        return self._estimate(time, angle)

    def _turns_are_flapping(self) -> bool:
        s = self.settings
        period, _ = self._first_period()
        t1 = self._turns[0][0]
        angles = [angle for _, angle in self._turns]
        # The fit needs samples from before the first turn on.
        covered = bool(self._recent) and self._recent[0][0] <= t1 and len(self._recent) >= 8
        margin = 1.0 + TURN_PERIOD_MARGIN  # turning points are a rough clock
        return (covered and all(0.5 * abs(a - b) >= s.min_amplitude
                                for a, b in zip(angles[:-1], angles[1:], strict=True))
                and 1.0 / (margin * s.max_frequency_hz) <= period
                <= margin / s.min_frequency_hz)

    def _find_turns(self, time: float, angle: float) -> None:
        """Turning points with a hysteresis of the minimum amplitude: a maximum
        is declared once the angle has fallen that far below the running
        maximum, and counts if the angle had risen that far to reach it (so
        that the noise of a wing held still is no turn; the same for minima).
        Time counts as seen without a turn, a gap for a quarter period at most."""
        step = min(self._last_dt, GAP_QUIET_PERIODS / self._glide_frequency())
        self._quiet_s += step
        self._seen_since_extreme += step
        if self._extreme_angle is None:
            self._extreme_angle, self._extreme_time = angle, time
            self._seen_since_extreme = 0.0
            self._opposite, self._opposite_of_extreme = angle, angle
            return
        hysteresis = self.settings.min_amplitude
        sign = 1.0 if self._rising else -1.0  # search for a max (+) or a min (-)
        if sign * (angle - self._opposite) < 0.0:
            self._opposite = angle  # the running opposite extreme since the last turn
        if sign * (angle - self._extreme_angle) >= 0.0:
            self._extreme_angle, self._extreme_time = angle, time
            self._seen_since_extreme = 0.0
            self._opposite_of_extreme = self._opposite
        elif sign * (self._extreme_angle - angle) > hysteresis:
            if sign * (self._extreme_angle - self._opposite_of_extreme) >= hysteresis:
                self._add_turn()
            self._rising = not self._rising
            self._opposite = self._opposite_of_extreme = self._extreme_angle
            self._extreme_angle, self._extreme_time = angle, time
            self._seen_since_extreme = 0.0

    def _add_turn(self) -> None:
        self._turns.append((self._extreme_time, self._extreme_angle))
        del self._turns[:-self._turns_needed()]
        self._quiet_s = self._seen_since_extreme

    def _glide_frequency(self) -> float:
        """The frequency whose periods measure quiet: the tracked flapping's,
        else the last tracked, else the slowest allowed."""
        if self.state in (TrackerState.TRACKING, TrackerState.LOCKED):
            return self._x[3] / TWO_PI
        return self._last_frequency_hz or self.settings.min_frequency_hz

    def _check_glide(self) -> None:
        """Gliding: no turning point seen for 1.5 periods, or an amplitude
        under the minimum."""
        flapping = self.state in (TrackerState.TRACKING, TrackerState.LOCKED)
        quiet = self._quiet_s > 1.5 / self._glide_frequency()
        if quiet or (flapping and self._x[1] < self.settings.min_amplitude):
            if self.state != TrackerState.GLIDING:
                self._turns.clear()
                self._extreme_angle = None  # a new search, from the wing held still
                self._last_frequency_hz = None
                self._glide_angle = self._last_angle
            self.state = TrackerState.GLIDING

    def _jerk_rate(self, omega: float) -> float:
        """The jerk intensity [Hz/s per sqrt(s)]: it scales with the frequency
        (a drive changes its rate in relative terms), and is
        frequency_rate_hz_per_s at REFERENCE_FREQUENCY_HZ."""
        return self.settings.frequency_rate_hz_per_s * omega / (TWO_PI * REFERENCE_FREQUENCY_HZ)

    def _filter(self, time: float, dt: float, angle: float) -> bool:
        """One predict-update step of the extended Kalman filter, in plain
        floats: on 5 x 5 matrices, numpy's per-call cost outweighs the
        arithmetic, and this runs at every sample. False where the sample is
        gated out (the prediction stands, the update is skipped)."""
        s = self.settings
        m, a, theta, w, w_rate = self._x
        # P is symmetric: its upper triangle, as 15 floats.
        ((p00, p01, p02, p03, p04), (_, p11, p12, p13, p14), (_, _, p22, p23, p24),
         (_, _, _, p33, p34), (_, _, _, _, p44)) = self._P
        # Predict: theta, w, wdot move as a constant-rate ramp, x' = F x with
        # F = I + dt*E(2,3) + dt^2/2*E(2,4) + dt*E(3,4); then P' = F P F^T + Q.
        # F adds into rows 2 and 3 of P (G = F P: G_2 = P_2 + dt*P_3 +
        # dt^2/2*P_4, G_3 = P_3 + dt*P_4), then into the same columns of G.
        half_dt2 = 0.5 * dt * dt
        theta += (w + 0.5 * w_rate * dt) * dt
        w += w_rate * dt
        g23 = p23 + dt * p33 + half_dt2 * p34
        g24 = p24 + dt * p34 + half_dt2 * p44
        g34 = p34 + dt * p44
        p22 = (p22 + dt * p23 + half_dt2 * p24) + dt * g23 + half_dt2 * g24
        p23, p24 = g23 + dt * g24, g24
        p33, p34 = (p33 + dt * p34) + dt * g34, g34
        p02, p12 = p02 + dt * p03 + half_dt2 * p04, p12 + dt * p13 + half_dt2 * p14
        p03, p13 = p03 + dt * p04, p13 + dt * p14
        # Q: a white jerk drives wdot; m and A wander as random walks.
        q_j = (TWO_PI * self._jerk_rate(w)) ** 2  # (rad/s^3)^2 per s
        q_ma = (AMPLITUDE_WANDER_FRACTION * s.min_amplitude) ** 2 * dt  # rad^2
        p00 += q_ma
        p11 += q_ma
        # The jerk's covariance over dt on (theta, w, wdot): q_j times
        # [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]].
        dt2 = dt * dt
        p22 += q_j * (dt2 * dt2 * dt / 20)
        p23 += q_j * (dt2 * dt2 / 8)
        p24 += q_j * (dt2 * dt / 6)
        p33 += q_j * (dt2 * dt / 3)
        p34 += q_j * (dt2 / 2)
        p44 += q_j * dt
        # Update with beta = m + A*(sin(theta) + S(theta)), the harmonics S
        # held by their own average: H = [1, sin + S, A*(cos + S'), 0, 0].
        sin_t, cos_t = math.sin(theta), math.cos(theta)
        harmonics = self._h
        locked = self.state is TrackerState.LOCKED
        if harmonics:
            stroke, stroke_slope, _ = harmonic_terms(harmonics, sin_t, cos_t)
            h1, h2 = sin_t + stroke, a * (cos_t + stroke_slope)
        else:  # the sinusoid of Eq. 1
            h1, h2 = sin_t, a * cos_t
        residual = angle - (m + a * h1)
        ph0 = p00 + h1 * p01 + h2 * p02  # P H^T
        ph1 = p01 + h1 * p11 + h2 * p12
        ph2 = p02 + h1 * p12 + h2 * p22
        ph3 = p03 + h1 * p13 + h2 * p23
        ph4 = p04 + h1 * p14 + h2 * p24
        innovation_variance = ph0 + h1 * ph1 + h2 * ph2 + s.angle_noise**2
        gate = s.gate_sigmas * s.gate_sigmas * innovation_variance
        # Gated once locked (before, the filter is still pulling in from the
        # hand-over fit, and the lock fit clears its window of outliers).
        gated = locked and not residual * residual <= gate  # NaN-safe
        if locked:
            self._gated_share += min(1.0, dt * w / TWO_PI) * (gated - self._gated_share)
        if gated:
            self._x = [m, a, theta % TWO_PI, w, w_rate]
            self._P = symmetric(p00, p01, p02, p03, p04, p11, p12, p13, p14,
                                p22, p23, p24, p33, p34, p44)
            if self._gated_since is None:
                self._gated_since = time
            self._track_residual(dt, gate)
            if self.state is not TrackerState.LOCKED:  # the lock detector let go
                return False
            if ((time - self._gated_since) * w >= TWO_PI * GATED_RUN_CYCLES
                    or self._gated_share > GATED_SHARE_LIMIT):
                # Not a spike: the stroke has changed beyond what the filter
                # follows. Acquire it anew.
                self.restarts += 1
                self._last_frequency_hz = w / TWO_PI
                self._reset(forget_flapping=False)
            return False
        self._gated_since = None
        k0, k1, k2, k3, k4 = (ph0 / innovation_variance, ph1 / innovation_variance,
                              ph2 / innovation_variance, ph3 / innovation_variance,
                              ph4 / innovation_variance)
        m, a, theta, w, w_rate = (m + k0 * residual, a + k1 * residual,
                                  theta + k2 * residual, w + k3 * residual,
                                  w_rate + k4 * residual)
        # P - K (P H^T)^T, symmetric: its upper triangle.
        p00, p01, p02, p03, p04 = (p00 - k0 * ph0, p01 - k0 * ph1, p02 - k0 * ph2,
                                   p03 - k0 * ph3, p04 - k0 * ph4)
        p11, p12, p13, p14 = p11 - k1 * ph1, p12 - k1 * ph2, p13 - k1 * ph3, p14 - k1 * ph4
        p22, p23, p24 = p22 - k2 * ph2, p23 - k2 * ph3, p24 - k2 * ph4
        p33, p34, p44 = p33 - k3 * ph3, p34 - k3 * ph4, p44 - k4 * ph4
        P = symmetric(p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44)
        if locked and harmonics and a > 0.0:
            # A running Fourier average of the residual: c_k += 2/n*r/A*sin(k*theta),
            # d_k += 2/n*r/A*cos(k*theta), over all n samples since (and in) the
            # lock fit until the exponential window of HARMONIC_AVERAGE_CYCLES
            # periods is the shorter.
            self._harmonic_samples += 1
            share = max(2.0 / self._harmonic_samples,
                        2.0 * dt * w / (TWO_PI * HARMONIC_AVERAGE_CYCLES))
            gain = min(0.5, share) * residual / a
            sin_k, cos_k = sin_t, cos_t
            for i in range(0, len(harmonics), 2):
                sin_k, cos_k = sin_k * cos_t + cos_k * sin_t, cos_k * cos_t - sin_k * sin_t
                harmonics[i] += gain * sin_k
                harmonics[i + 1] += gain * cos_k
        if a < 0:  # the same stroke: A -> -A, theta -> theta + pi, and the
            a, theta = -a, theta + math.pi  # relative harmonics of even k flip
            for i in range(0, len(harmonics), 4):  # k = 2, 4, ...
                harmonics[i], harmonics[i + 1] = -harmonics[i], -harmonics[i + 1]
        theta %= TWO_PI
        w = min(max(w, TWO_PI * s.min_frequency_hz), TWO_PI * s.max_frequency_hz)
        self._x = [m, a, theta, w, w_rate]
        self._P = P
        # One sum: it is finite only if every term is (inf and NaN propagate).
        if not (math.isfinite(m + a + theta + w + w_rate + sum(harmonics))
                and a <= MAX_FLAP_ANGLE):
            self.restarts += 1  # never carried on: a state that diverged
            self._reset()
            return True
        # Lock detector: the residual's running mean square over about a
        # period. Lock is lost when it is clearly above what the sensor noise
        # and a small waveform mismatch explain; acquisition then starts anew.
        if self.state is TrackerState.LOCKED:
            self._track_residual(dt, residual * residual)
        return True

    def _harmonic_sigma(self, omega: float) -> float:
        """The noise of a relative harmonic coefficient: a Fourier coefficient
        from n samples of noise sigma has sigma*sqrt(2/n), here over the
        samples the average holds (its window, once it has filled)."""
        if not self._h or not self._x[1] > 0.0:
            return math.inf
        samples = self._harmonic_samples
        if self.state is TrackerState.LOCKED and self._last_dt > 0.0:
            window = TWO_PI * HARMONIC_AVERAGE_CYCLES / (omega * self._last_dt)
            samples = min(samples, window)
        return self.settings.angle_noise / self._x[1] * math.sqrt(2.0 / samples)

    def _track_residual(self, dt: float, squared: float) -> None:
        """The lock detector's running mean square (a gated sample counts at
        the gate); lock is lost above the limit."""
        s, x = self.settings, self._x
        weight = min(1.0, dt * x[3] / TWO_PI)
        self._residual_ms += weight * (squared - self._residual_ms)
        limit = max(LOCK_LOSS_NOISE_FACTOR * s.angle_noise,
                    LOCK_LOSS_AMPLITUDE_FRACTION * x[1])
        if self._residual_ms > limit * limit:
            self._last_frequency_hz = x[3] / TWO_PI
            self._reset(forget_flapping=False)

    def _estimate(self, time: float, angle: float) -> FlapEstimate:
        if self.state in (TrackerState.TRACKING, TrackerState.LOCKED):
            m, a, theta, w, w_rate = self._x
            sin_t, cos_t = math.sin(theta), math.cos(theta)
            harmonics = self._h
            if harmonics:
                stroke, slope, curvature = harmonic_terms(harmonics, sin_t, cos_t)
                angle, rate = m + a * (sin_t + stroke), a * w * (cos_t + slope)
                accel = a * w * w * (curvature - sin_t)
            else:  # the sinusoid of Eq. 1
                angle, rate, accel = m + a * sin_t, a * w * cos_t, -a * w * w * sin_t
            return FlapEstimate(time, self.state, m, a, w / TWO_PI, theta, angle, rate, accel,
                                math.sqrt(max(self._P[3][3], 0.0)) / TWO_PI,
                                w_rate / TWO_PI, tuple(harmonics),
                                math.sqrt(max(self._P[4][4], 0.0)) / TWO_PI,
                                self._harmonic_sigma(w))
        if self.state is TrackerState.GLIDING:
            # The dihedral, averaged against the sensor noise.
            weight = min(1.0, self._last_dt / GLIDE_AVERAGE_S)
            self._glide_angle += weight * (angle - self._glide_angle)
            angle = self._glide_angle
        # Not flapping (or not yet known): the wing as measured, at rest.
        return FlapEstimate(time, self.state, angle, 0.0, 0.0, 0.0, angle, 0.0, 0.0,
                            math.inf)
