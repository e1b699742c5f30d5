"""Online tracking of the flapping from timestamped flap-angle samples.

The flap angle is modelled as ``beta = m + A*sin(theta)``, ``dtheta/dt = w``
(the prescribed motion of Eq. 1, about a mean dihedral m). Each sample costs
the same, whatever the history:

* **acquiring**: turning points, found with a hysteresis of the minimum
  amplitude, give a first half-period frequency; a least-squares sinusoid fit
  over the samples since (once, at hand-over, on a bounded buffer) turns it
  into a mean, amplitude, phase and frequency good to about 1.5 %;
* **tracking**: the filter runs from that fit; once the buffer spans 1.5
  periods a second fit, good to about 0.1 %, re-seeds it;
* **locked**: an extended Kalman filter on (m, A, theta, w, wdot)
  uses each sample at its own time stamp (so irregular sampling costs nothing).
  The frequency rate wdot is a state, so a steady ramp is followed without
  lag; a white jerk of the configured size lets the rate itself change. Lock
  is lost (and acquisition starts anew) when the residual's running RMS is
  clearly above the sensor noise;
* **gliding**: no turning point for 1.5 periods of the slowest tracked
  flapping, or an amplitude under the minimum: the wing holds still at the
  measured dihedral.

Samples are rejected (and counted) when not finite or when their time stamp
does not advance (by up to ``max_gap_s`` backwards); a gap, or a jump of the
time stamps by more than ``max_gap_s`` either way, restarts acquisition.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import numpy as np

TWO_PI = 2.0 * math.pi
#: How fast mean and amplitude may wander, as a share of the minimum amplitude
#: per sqrt(second).
AMPLITUDE_WANDER_FRACTION = 0.1
#: The flap frequency at which the jerk noise is frequency_rate_hz_per_s.
REFERENCE_FREQUENCY_HZ = 4.0
#: Time constant [s] of the average that gives the dihedral while gliding.
GLIDE_AVERAGE_S = 0.2
#: Samples kept while acquiring, for the hand-over fit (1.5 s at 1 kHz).
ACQUISITION_BUFFER = 1500
#: 1-sigma relative frequency error and frequency-rate error [Hz/s] assumed
#: for the hand-over fit.
FIT_FREQUENCY_SIGMA = 0.015
FIT_RATE_SIGMA_HZ_PER_S = 0.1
#: Relative frequencies tried by the hand-over fit around the half-period guess,
#: and by the lock fit around the filter's frequency.
FIT_FREQUENCIES = np.linspace(0.7, 1.3, 31)
LOCK_FIT_FREQUENCIES = np.linspace(0.95, 1.05, 21)
#: Lock is lost when the residual RMS exceeds this many sensor-noise sigmas, or
#: this share of the amplitude, whichever is larger.
LOCK_LOSS_NOISE_FACTOR = 4.0
LOCK_LOSS_AMPLITUDE_FRACTION = 0.2
#: Periods of samples the lock fit needs, and the accuracy assumed for it.
LOCK_FIT_CYCLES = 1.5
LOCK_FIT_FREQUENCY_SIGMA = 0.003


def diagonal(values) -> list[list[float]]:
    """A diagonal matrix as a list of rows."""
    return [[v if i == j else 0.0 for j in range(len(values))] for i, v in enumerate(values)]


def fit_sinusoid(times: np.ndarray, angles: np.ndarray, omega_guess: float,
                 grid: np.ndarray = FIT_FREQUENCIES, omega_rate: float = 0.0):
    """Least-squares fit of m + a*sin(psi) + b*cos(psi), psi = w*t + wdot*t^2/2
    with t from the latest sample and wdot given (0: a plain sinusoid), over a
    grid of w (``grid`` times the guess), refined by a parabola through the
    residuals at the best three. Returns (m, A, phase and w at times[-1])."""
    t = times - times[-1]  # phase referred to the latest sample
    chirp = 0.5 * omega_rate * t * t
    def solve(omegas):
        wt = np.outer(omegas, t) + chirp
        basis = np.stack([np.ones_like(wt), np.sin(wt), np.cos(wt)], axis=1)  # (k, 3, n)
        normal = basis @ basis.transpose(0, 2, 1)
        rhs = basis @ angles
        coefficients = np.linalg.solve(normal, rhs[..., None])[..., 0]
        residual = angles - np.einsum("kj,kjn->kn", coefficients, basis)
        return coefficients, np.sum(residual**2, axis=1)
    omegas = omega_guess * grid
    _, cost = solve(omegas)
    i = int(np.clip(np.argmin(cost), 1, omegas.size - 2))
    c0, c1, c2 = cost[i - 1:i + 2]
    curvature = c0 - 2 * c1 + c2
    shift = 0.5 * (c0 - c2) / curvature if curvature > 0 else 0.0
    omega = omegas[i] + np.clip(shift, -1, 1) * (omegas[1] - omegas[0])
    (m, a, b), = solve(np.array([omega]))[0]
    return m, math.hypot(a, b), math.atan2(b, a), omega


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
    frequency_rate_hz_per_s: float = 0.1
    max_gap_s: float = 0.25


@dataclass(slots=True)
class FlapEstimate:
    """The tracked flapping at the time of the latest sample.

    ``flap_angle``, ``flap_rate``, ``flap_accel`` are the filtered beta and its
    first two time derivatives [rad, rad/s, rad/s^2]; ``phase`` is theta in
    [0, 2*pi) with beta = mean + amplitude*sin(phase).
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


class FlapTracker:
    """Tracks mean, amplitude, frequency and phase of the flap angle."""

    def __init__(self, settings: TrackerSettings | None = None):
        self.settings = settings or TrackerSettings()
        self.rejected_samples = 0
        self.restarts = 0
        self._last_time: float | None = None
        self._last_angle = 0.0
        self._last_dt = 0.0
        self._glide_angle = 0.0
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
            self._search_start = math.nan  # time of the first sample of the search
            self._last_turn_time: float | None = None
            self._last_frequency_hz: float | None = None
        self._turns: list[tuple[float, float]] = []  # last turns; older ones belong
        # to an old fit (after a lost lock)
        self._recent: deque[tuple[float, float]] = deque(maxlen=ACQUISITION_BUFFER)
        self._x = [0.0] * 5  # m, A, theta, w, wdot
        self._P = diagonal([1.0] * 5)

    def _start_filter(self) -> None:
        """Hand over to the Kalman filter, seeded by a sinusoid fit over the
        samples since a half period before the first of the turning points."""
        (t1, _), (t2, _) = self._turns[-2], self._turns[-1]
        guess = math.pi / (t2 - t1)  # half a period between a max and a min
        since = t1 - (t2 - t1)
        kept = [sample for sample in self._recent if sample[0] >= since]
        window = np.array(kept)
        mean, amplitude, phase, omega = fit_sinusoid(window[:, 0], window[:, 1], guess)
        s = self.settings
        omega = min(max(omega, TWO_PI * s.min_frequency_hz), TWO_PI * s.max_frequency_hz)
        self._x = [mean, amplitude, phase % TWO_PI, omega, 0.0]
        # The fit over about one cycle is good to ~1.5 % in frequency and ~2 deg
        # in phase (measured on synthetic flights); the frequency rate starts
        # near zero. A looser start lets the first updates wander.
        self._P = diagonal([(2 * s.angle_noise) ** 2, (0.02 * amplitude) ** 2,
                            math.radians(3.0) ** 2, (FIT_FREQUENCY_SIGMA * omega) ** 2,
                            (TWO_PI * FIT_RATE_SIGMA_HZ_PER_S) ** 2])
        self.state = TrackerState.TRACKING
        self._recent = deque(kept, maxlen=ACQUISITION_BUFFER)

    def _lock_fit(self) -> None:
        """Re-seed the filter from a fit over the 1.5 periods buffered since
        hand-over, and lock."""
        window = np.array(self._recent)
        # The filter's frequency rate, so that a ramp does not bias the fit, but
        # only where it is significant: a noisy rate would bias a steady fit.
        ramping = abs(self._x[4]) > 3.0 * math.sqrt(self._P[4][4])
        omega_rate = self._x[4] if ramping else 0.0
        mean, amplitude, phase, omega = fit_sinusoid(window[:, 0], window[:, 1], self._x[3],
                                                     LOCK_FIT_FREQUENCIES, omega_rate)
        s = self.settings
        # The rate's uncertainty: the filter's own while ramping, else about
        # its steady-state value (half the jerk rate; a looser start lets the
        # rate wander in the first cycle after lock).
        rate_variance = (self._P[4][4] if ramping
                         else (0.5 * TWO_PI * self._jerk_rate(omega)) ** 2)
        self._x = [mean, amplitude, phase % TWO_PI, omega, omega_rate]
        self._residual_ms = s.angle_noise**2
        self._P = diagonal([s.angle_noise**2, (0.01 * amplitude) ** 2, math.radians(1.0) ** 2,
                            (LOCK_FIT_FREQUENCY_SIGMA * omega) ** 2, rate_variance])
        self._recent.clear()
        self.state = TrackerState.LOCKED

    # -- one sample ---------------------------------------------------------------

    def update(self, time: float, angle: float) -> FlapEstimate | None:
        """Take one sample (time [s], flap angle [rad]). Returns the estimate,
        or None when the sample is rejected."""
        if not (math.isfinite(time) and math.isfinite(angle)):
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
        self._last_time, self._last_angle, self._last_dt = time, angle, dt
        self._find_turns(time, angle)
        if self.state is not TrackerState.LOCKED:
            self._recent.append((time, angle))
        if self.state in (TrackerState.ACQUIRING, TrackerState.GLIDING):
            if len(self._turns) >= 2 and self._turns_are_flapping():
                self._start_filter()
        elif dt > 0.0:
            self._filter(dt, angle)
            if (self.state is TrackerState.TRACKING and self._recent
                    and (time - self._recent[0][0]) * self._x[3] >= TWO_PI * LOCK_FIT_CYCLES):
                self._lock_fit()
        self._check_glide(time)
        return self._estimate(time, angle)

    def _turns_are_flapping(self) -> bool:
        (t1, a1), (t2, a2) = self._turns[-2], self._turns[-1]
        s = self.settings
        half_period = t2 - t1
        # The fit needs samples from a half period before the first turn on.
        covered = bool(self._recent) and self._recent[0][0] <= t1 and len(self._recent) >= 8
        return (covered and 0.5 * abs(a1 - a2) >= s.min_amplitude
                and 0.5 / s.max_frequency_hz <= half_period <= 0.5 / s.min_frequency_hz)

    def _find_turns(self, time: float, angle: float) -> None:
        """Turning points with a hysteresis of the minimum amplitude: a maximum
        is declared once the angle has fallen that far below the running
        maximum (and the same for minima)."""
        if self._extreme_angle is None:
            self._extreme_angle, self._extreme_time = angle, time
            self._search_start = time
            return
        hysteresis = self.settings.min_amplitude
        if self._rising:
            if angle >= self._extreme_angle:
                self._extreme_angle, self._extreme_time = angle, time
            elif angle < self._extreme_angle - hysteresis:
                self._add_turn()
                self._rising = False
                self._extreme_angle, self._extreme_time = angle, time
        else:
            if angle <= self._extreme_angle:
                self._extreme_angle, self._extreme_time = angle, time
            elif angle > self._extreme_angle + hysteresis:
                self._add_turn()
                self._rising = True
                self._extreme_angle, self._extreme_time = angle, time

    def _add_turn(self) -> None:
        if self._extreme_time == self._search_start:
            return  # the first sample is no turning point: the signal only left it
        self._turns.append((self._extreme_time, self._extreme_angle))
        del self._turns[:-2]
        self._last_turn_time = self._extreme_time

    def _check_glide(self, time: float) -> None:
        """Gliding: no turning point for 1.5 periods (of the tracked flapping,
        else of the slowest tracked), or an amplitude under the minimum."""
        s = self.settings
        if self._last_turn_time is None:
            self._last_turn_time = time  # quiet since the (re)start
        flapping = self.state in (TrackerState.TRACKING, TrackerState.LOCKED)
        frequency = (self._x[3] / TWO_PI if flapping
                     else self._last_frequency_hz or s.min_frequency_hz)
        quiet = time - self._last_turn_time > 1.5 / frequency
        if quiet or (flapping and self._x[1] < s.min_amplitude):
            if self.state != TrackerState.GLIDING:
                self._turns.clear()
                self._last_frequency_hz = None
                self._glide_angle = self._last_angle
            self.state = TrackerState.GLIDING

    def _jerk_rate(self, omega: float) -> float:
        """The jerk intensity [Hz/s per sqrt(s)]: it scales with the frequency
        (a drive changes its rate in relative terms), and is
        frequency_rate_hz_per_s at REFERENCE_FREQUENCY_HZ."""
        return self.settings.frequency_rate_hz_per_s * omega / (TWO_PI * REFERENCE_FREQUENCY_HZ)

    def _filter(self, dt: float, angle: float) -> None:
        """One predict-update step of the extended Kalman filter, in plain
        floats: on 5 x 5 matrices, numpy's per-call cost outweighs the
        arithmetic, and this runs at every sample."""
        s = self.settings
        m, a, theta, w, w_rate = self._x
        P = self._P
        # Predict: theta, w, wdot move as a constant-rate ramp, x' = F x with
        # F = I + dt*E(2,3) + dt^2/2*E(2,4) + dt*E(3,4); then P' = F P F^T + Q.
        half_dt2 = 0.5 * dt * dt
        theta += (w + 0.5 * w_rate * dt) * dt
        w += w_rate * dt
        row2, row3, row4 = P[2], P[3], P[4]
        P = [P[0][:], P[1][:],
             [row2[j] + dt * row3[j] + half_dt2 * row4[j] for j in range(5)],
             [row3[j] + dt * row4[j] for j in range(5)],
             row4[:]]
        for row in P:
            col3, col4 = row[3], row[4]
            row[2] += dt * col3 + half_dt2 * col4
            row[3] = col3 + dt * col4
        # Q: a white jerk drives wdot; m and A wander as random walks.
        q_j = (TWO_PI * self._jerk_rate(w)) ** 2  # (rad/s^3)^2 per s
        q_ma = (AMPLITUDE_WANDER_FRACTION * s.min_amplitude) ** 2 * dt  # rad^2
        dt2 = dt * dt
        P[0][0] += q_ma
        P[1][1] += q_ma
        jerk = ((dt2 * dt2 * dt / 20, dt2 * dt2 / 8, dt2 * dt / 6),
                (dt2 * dt2 / 8, dt2 * dt / 3, dt2 / 2),
                (dt2 * dt / 6, dt2 / 2, dt))
        for i in range(3):
            for j in range(3):
                P[2 + i][2 + j] += q_j * jerk[i][j]
        # Update with beta = m + A*sin(theta): H = [1, sin, A*cos, 0, 0].
        sin_t, cos_t = math.sin(theta), math.cos(theta)
        h2 = a * cos_t
        residual = angle - (m + a * sin_t)
        PH = [row[0] + sin_t * row[1] + h2 * row[2] for row in P]
        innovation_variance = PH[0] + sin_t * PH[1] + h2 * PH[2] + s.angle_noise**2
        K = [v / innovation_variance for v in PH]
        m, a, theta, w, w_rate = (m + K[0] * residual, a + K[1] * residual,
                                  theta + K[2] * residual, w + K[3] * residual,
                                  w_rate + K[4] * residual)
        for i in range(5):  # P - K PH^T is symmetric: compute one triangle
            for j in range(i, 5):
                P[i][j] -= K[i] * PH[j]
                P[j][i] = P[i][j]
        if a < 0:  # the same sinusoid: A -> -A, theta -> theta + pi
            a, theta = -a, theta + math.pi
        theta %= TWO_PI
        w = min(max(w, TWO_PI * s.min_frequency_hz), TWO_PI * s.max_frequency_hz)
        self._x, self._P = [m, a, theta, w, w_rate], P
        x = self._x
        # Lock detector: the residual's running mean square over about a
        # period. Lock is lost when it is clearly above what the sensor noise
        # and a small waveform mismatch explain; acquisition then starts anew.
        if self.state is TrackerState.LOCKED:
            weight = min(1.0, dt * x[3] / TWO_PI)
            self._residual_ms += weight * (residual * residual - self._residual_ms)
            limit = max(LOCK_LOSS_NOISE_FACTOR * s.angle_noise,
                        LOCK_LOSS_AMPLITUDE_FRACTION * x[1])
            if self._residual_ms > limit * limit:
                self._last_frequency_hz = x[3] / TWO_PI
                self._reset(forget_flapping=False)

    def _estimate(self, time: float, angle: float) -> FlapEstimate:
        if self.state in (TrackerState.TRACKING, TrackerState.LOCKED):
            m, a, theta, w, w_rate = self._x
            sin_t, cos_t = math.sin(theta), math.cos(theta)
            return FlapEstimate(time, self.state, m, a, w / TWO_PI, theta,
                                m + a * sin_t, a * w * cos_t, -a * w * w * sin_t,
                                math.sqrt(max(self._P[3][3], 0.0)) / TWO_PI,
                                w_rate / TWO_PI)
        if self.state is TrackerState.GLIDING:
            # The dihedral, averaged against the sensor noise.
            weight = min(1.0, self._last_dt / GLIDE_AVERAGE_S)
            self._glide_angle += weight * (angle - self._glide_angle)
            angle = self._glide_angle
        # Not flapping (or not yet known): the wing as measured, at rest.
        return FlapEstimate(time, self.state, angle, 0.0, 0.0, 0.0, angle, 0.0, 0.0,
                            math.inf)
