# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The onboard estimator: flap samples, airspeed, pitch and air data in;
instantaneous and cycle-mean aerodynamics out. No ROS here: ``aero_node`` and
``orni-aero replay`` are adapters over :class:`AeroEstimator`.

The flap samples are the clock: each accepted sample gives one estimate, at
its own time stamp, from the latest other inputs. An estimate is made only
when it can be trusted: the tracker is locked on the flapping (or the wing
glides), and the airspeed is fresh, finite and positive. Otherwise
:meth:`AeroEstimator.flap_sample` returns the reasons instead, and nothing is
published: no repeated or made-up numbers.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from orni_aero.aero.frames import body_drag_force, body_force, flight_path_angle
from orni_aero.aero.model import (
    STANDARD_GRAVITY,
    CycleKinematics,
    CycleResult,
    InstantResult,
    KinematicState,
)
from orni_aero.aircraft import (
    drive_power,
    kinematics_from_config,
    model_from_config,
    weight_n,
    wing_from_config,
)
from orni_aero.config import MAX_AIRSPEED, MIN_AIRSPEED, Config
from orni_aero.onboard.calibration import Calibration, CalibrationState, CycleAverage
from orni_aero.onboard.events import (
    ACCEL,
    AIRSPEED,
    ATTITUDE,
    BATTERY,
    CLIMB,
    FLAP,
    PRESSURE,
    SIDESLIP,
    TEMPERATURE,
    Event,
)
from orni_aero.onboard.inputs import INPUTS
from orni_aero.onboard.tracker import (
    FlapEstimate,
    FlapTracker,
    TrackerSettings,
    TrackerState,
    stroke_harmonics,
)
from orni_aero.timing import RateMeter

GAS_CONSTANT_AIR = 287.05  # J/(kg K), dry air
#: The kinds of reason a flap sample gives no estimate (Refusal.kinds).
REJECTED, NOT_LOCKED = "flap sample rejected", "tracker not locked"
NO_AIRSPEED, INVALID_AIRSPEED, STALE_AIRSPEED = "no airspeed", "airspeed invalid", \
    "airspeed stale"
MODEL_FAILURE = "model failure"
NON_FINITE = "the model gave a non-finite result at the tracked kinematics"
REFUSAL_KINDS = (REJECTED, NOT_LOCKED, NO_AIRSPEED, INVALID_AIRSPEED, STALE_AIRSPEED,
                 MODEL_FAILURE)
#: Time constant, in periods, of the average that gives the cycle its
#: amplitude, mean and harmonics (its frequency: one period).
STROKE_AVERAGE_CYCLES = 3.0


def density_from_air_data(pressure_pa: float, temperature_c: float) -> float:
    """Ideal-gas density of dry air [kg/m^3]."""
    return pressure_pa / (GAS_CONSTANT_AIR * (temperature_c + 273.15))


def tracker_settings(cfg: Config) -> TrackerSettings:
    t = cfg.tracker
    return TrackerSettings(
        angle_noise=math.radians(t.angle_noise_deg),
        min_amplitude=math.radians(t.min_amplitude_deg),
        min_frequency_hz=t.min_frequency_hz,
        max_frequency_hz=t.max_frequency_hz,
        frequency_rate_hz_per_s=t.frequency_rate_hz_per_s,
        max_gap_s=t.max_gap_s,
        harmonics=t.harmonics,
        gate_sigmas=t.gate_sigmas,
    )


class Sample(NamedTuple):
    """The latest value of an input and when it was taken (a new one for
    each sample: never changed, so a snapshot shares them; a tuple, made
    for every input sample at a fraction of a frozen dataclass's cost)."""

    value: Any = math.nan
    time: float = -math.inf
    valid: bool = False

    def age(self, now: float) -> float:
        return now - self.time


@dataclass(frozen=True, slots=True)
class Forces:
    """The force of both wings, in wind axes (thrust along the flight path,
    lift normal to it) and in body axes (x forward, z up) [N]."""

    thrust: float
    lift: float
    body_x: float
    body_z: float

    @classmethod
    def of(cls, thrust: float, lift: float, angle_of_attack: float) -> Forces:
        return cls(thrust, lift, *body_force(thrust, lift, angle_of_attack))


class CycleRecord(NamedTuple):
    """One whole cycle of accelerometer data, flown with a locked tracker:
    the measured cycle-mean force in body axes (mass times the mean specific
    force) [N], the model's cycle-mean thrust and lift (wind axes) [N], the
    dynamic pressure [Pa] and angle of attack [rad] they are at, the model's
    shaft power [W] (what aero/power_mean publishes), the airspeed [m/s], the
    flapping frequency [Hz], and the battery's mean power over the cycle [W]
    (NaN: no fresh battery data). What ``orni-aero identify`` fits."""

    time: float
    measured_x: float
    measured_z: float
    thrust: float
    lift: float
    dynamic_pressure: float
    angle_of_attack: float
    shaft_power: float
    airspeed: float
    frequency_hz: float
    electrical_power: float


@dataclass(kw_only=True)
class Estimate:
    """One estimate, at the time of a flap sample (built by name: 17 fields).

    ``instant`` and ``cycle`` are the model's results; ``instant_forces``
    and ``mean_forces`` the forces published from them (scaled by the calibration's lift factor
    when ``calibration.apply``). ``measured_mean`` is the accelerometer's
    cycle-mean force in body axes (None until a whole valid cycle of it)."""

    time: float
    flap: FlapEstimate
    airspeed: float
    angle_of_attack: float
    flight_path: float
    density: float
    instant: InstantResult
    cycle: CycleResult
    #: Root-chord reduced frequency w*c0/(2U) of the tracked flapping.
    reduced_frequency: float
    #: The kinematics the cycle means are of (the tracked stroke, averaged
    #: over about a period).
    cycle_kinematics: CycleKinematics
    instant_forces: Forces
    mean_forces: Forces
    measured_mean: tuple[float, float] | None = None
    calibration: CalibrationState | None = None
    #: What the published lift is of the model's: the lift factor where
    #: calibration.apply and the fit is trusted, else 1.
    lift_scale: float = 1.0
    #: The weight [N], for the published lift-to-weight ratio.
    weight_n: float = math.nan
    #: Whether ``lift_scale`` is the calibration's (applied and trusted).
    lift_factor_applied: bool = False
    #: The battery's power the cycle needs [W], where a drive is configured
    #: (drive.efficiency, drive.idle_power_w), else None.
    power_electrical: float | None = None
    #: (model, KinematicState) of an instant not evaluated yet
    #: (AeroEstimator.defer_instants): ``instant`` and ``instant_forces``
    #: are None until :func:`complete_instants`.
    deferred: tuple | None = None

    @property
    def lift_to_weight(self) -> float:
        """The cycle-mean lift as published (calibrated where it is applied)
        over the weight."""
        return self.mean_forces.lift / self.weight_n


@dataclass
class Counters:
    flap_samples: int = 0
    rejected_flap: int = 0
    #: Samples refused as invalid (non-finite, out of range), by input kind
    #: (events.AIRSPEED ...; the flap angle's are rejected_flap).
    invalid: Counter = field(default_factory=Counter)
    cycle_evaluations: int = 0
    estimates: int = 0
    refused: int = 0
    model_failures: int = 0
    #: Flap samples that did not come, from the gaps in their stamps.
    missing_flap: int = 0
    #: Samples without an estimate, by the kind of reason (a sample may have
    #: two: no lock and no airspeed).
    refusals: Counter = field(default_factory=Counter)

    def invalid_by_input(self) -> dict[str, int]:
        """Every input's refused samples, by kind (the flap angle's apart)."""
        return {i.kind: self.invalid[i.kind] for i in INPUTS if i.kind != FLAP}


@dataclass
class Refusal:
    """Why a flap sample gave no estimate: the reasons as text, and their
    kinds (REFUSAL_KINDS) for counting."""

    time: float
    reasons: list[str] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class EstimatorSnapshot:
    """What the diagnostics read of the estimator at one time ``now``: copies
    and immutable values, taken by :meth:`AeroEstimator.snapshot`; the
    statuses of onboard/diagnostics.py are functions of it alone."""

    now: float
    cfg: Config
    #: The latest sample of each input kind (Sample: value, time, valid).
    latest: dict[str, Sample]
    #: Receive rate of each input [Hz].
    rates: dict[str, float]
    imu_fresh: bool
    air_data_fresh: bool
    climb_fresh: bool
    #: Whether each optional input was ever heard: one heard and now stale
    #: has a configured value standing in for it (a WARN), one never heard
    #: is an assumption of the configuration (said, at OK).
    imu_heard: bool
    air_data_heard: bool
    climb_heard: bool
    counters: Counters
    tracker_restarts: int
    last_flap_estimate: FlapEstimate | None
    last_estimate: Estimate | None
    last_refusal: Refusal | None
    #: The uncalibrated model's body force of the latest estimate [N], for
    #: the accelerometer check (None without an estimate).
    predicted_body_force: tuple[float, float] | None
    calibration: CalibrationState
    weight_n: float
    estimating: bool
    #: The sideslip angle [rad] where a fresh one is known, else None.
    sideslip: float | None = None

    flap = property(lambda self: self.latest[FLAP])
    airspeed = property(lambda self: self.latest[AIRSPEED])


class AeroEstimator:
    """Tracks the flapping and runs the model at each flap sample."""

    def __init__(self, cfg: Config, defer_instants: bool = False):
        self.counters = Counters()
        #: Estimates made without their instant (``instant`` None, its state
        #: in ``deferred``), for :func:`complete_instants` to evaluate many at
        #: once: a replay's rows, where no output needs a sample's instant as
        #: it comes (the node publishes each one, and never defers).
        self.defer_instants = defer_instants
        #: Every whole cycle of accelerometer data, kept where a caller asks
        #: (a list: ``identify``), across restarts; None: not kept.
        self.cycles: list[CycleRecord] | None = None
        self._start(cfg, restarts=0)

    def _start(self, cfg: Config, restarts: int) -> None:
        """Every input, the tracking and the calibration as at start."""
        #: The latest sample of each input kind of the inputs table.
        self.latest: dict[str, Sample] = {i.kind: Sample() for i in INPUTS}
        #: The battery's power over time, for its mean over a cycle.
        self._electrical = CycleAverage()
        #: The rate of each input over its own stamps (the inputs status).
        self.rates = {"flap": RateMeter(), "airspeed": RateMeter(), "imu": RateMeter()}
        self.last_estimate: Estimate | None = None
        self.last_refusal: Refusal | None = None
        self.last_flap_estimate: FlapEstimate | None = None
        self._usual_interval, self._intervals_seen = 0.0, 0
        self._last_flap_time = -math.inf
        self.tracker: FlapTracker | None = None
        self.calibration: Calibration | None = None
        self._calibration_settings: tuple | None = None
        self.configure(cfg)
        self.tracker.restarts = restarts

    # The latest samples by name, read-only: the store is ``latest``.
    flap = property(lambda self: self.latest[FLAP])
    airspeed = property(lambda self: self.latest[AIRSPEED])
    pitch = property(lambda self: self.latest[ATTITUDE])
    climb = property(lambda self: self.latest[CLIMB])
    pressure = property(lambda self: self.latest[PRESSURE])
    temperature = property(lambda self: self.latest[TEMPERATURE])

    def configure(self, cfg: Config) -> None:
        """Take a (validated) configuration; keeps the tracker if its settings
        are unchanged, so that a runtime parameter change does not lose lock."""
        self.cfg = cfg
        self.wing = wing_from_config(cfg)
        settings = tracker_settings(cfg)
        if self.tracker is None or self.tracker.settings != settings:
            self.tracker = FlapTracker(settings)
        self._density_of_model: float | None = None
        self._model = None
        self._cycle: CycleResult | None = None
        self._cycle_key: tuple | None = None
        self._cycle_kinematics_used: CycleKinematics | None = None
        self._mean_key: tuple | None = None
        # frequency, amplitude, mean, harmonic coefficients
        self._averaged: list[float] | None = None
        # Settings read at every sample, looked up once.
        self._airspeed_timeout = cfg.inputs.airspeed_error_timeout_s
        self._velocity_timeout = cfg.inputs.velocity_timeout_s
        self._lift_scale_applied = cfg.calibration.apply
        # The calibration carries over a parameter change that leaves its
        # prior and the mass as they were (as the tracker keeps its lock).
        calibration_settings = (cfg.body.drag_area_m2, cfg.calibration.time_constant_s,
                                cfg.mass.weight_kg, tuple(cfg.calibration.lift_factor_range),
                                cfg.calibration.gate_sigmas)
        if calibration_settings != self._calibration_settings:
            self._calibration_settings = calibration_settings
            self.calibration = Calibration(
                cfg.body.drag_area_m2, cfg.calibration.time_constant_s,
                weight_n(cfg), tuple(cfg.calibration.lift_factor_range),
                cfg.calibration.gate_sigmas)
            self._accelerations = CycleAverage()
            self._last_cycle_end = -math.inf
            self._measured_mean: tuple[float, float] | None = None
            self._measured_at = -math.inf
        self._flap_error_timeout = cfg.inputs.flap_error_timeout_s
        self._imu_timeout = cfg.inputs.imu_timeout_s
        self._air_data_timeout = cfg.inputs.air_data_timeout_s
        self._cycle_tolerance = cfg.tracker.cycle_tolerance
        self._n_time_steps = cfg.model.n_time_steps
        self._root_chord = cfg.wing.root_chord_m
        self._default_density = cfg.air.density_kg_m3
        configured = kinematics_from_config(cfg)
        self._twist_gradient_amplitude = configured.twist_gradient_amplitude
        self._twist_phase = configured.twist_phase
        self._default_incidence = configured.axis_incidence
        # The drive, looked up once: each estimate's electrical power from it.
        self._drive = (cfg.drive.efficiency, cfg.drive.idle_power_w)

    def start_afresh(self) -> None:
        """Forget every input, the tracking and the calibration, as at start,
        keeping the counters (a log whose time went back: another flight)."""
        self._start(self.cfg, restarts=self.tracker.restarts + 1)

    # -- inputs -------------------------------------------------------------

    def feed(self, event: Event) -> Estimate | Refusal | None:
        """One input event (what every source yields): :meth:`sample`."""
        return self.sample(event.kind, event.time, event.value)

    def sample(self, kind: str, time: float, value) -> Estimate | Refusal | None:
        """An input of ``kind`` (``onboard/events.py``) at ``time`` [s], to its
        method below: a flap sample's estimate or refusal, None for the other
        inputs (kept for the next)."""
        if kind == FLAP:  # the per-sample path: no table lookup
            return self.flap_sample(time, value)
        method, arguments = _INPUT_METHODS[kind]
        method(self, time, *arguments(value))
        return None

    def airspeed_sample(self, time: float, airspeed: float) -> bool:
        """The true airspeed [m/s]; valid from MIN_AIRSPEED to MAX_AIRSPEED
        (the range of kinematics.airspeed_m_s), else counted as invalid."""
        ok = (math.isfinite(airspeed) and MIN_AIRSPEED <= airspeed <= MAX_AIRSPEED
              and math.isfinite(time))
        if math.isfinite(time):
            self.rates["airspeed"].note(time)
        self.latest[AIRSPEED] = Sample(airspeed, time, ok)
        if not ok:
            self.counters.invalid[AIRSPEED] += 1
        return ok

    def pitch_sample(self, time: float, pitch: float) -> bool:
        ok = math.isfinite(pitch) and abs(pitch) < 0.5 * math.pi and math.isfinite(time)
        if ok:
            self.rates["imu"].note(time)
            self.latest[ATTITUDE] = Sample(pitch, time, True)
        else:
            self.counters.invalid[ATTITUDE] += 1
        return ok

    def sideslip_sample(self, time: float, sideslip: float) -> bool:
        """The sideslip angle [rad] (a vane's): the strip theory assumes
        symmetric flight, so a large one puts the estimate outside the
        model's envelope (the envelope status says so)."""
        ok = math.isfinite(sideslip) and abs(sideslip) < 0.5 * math.pi and math.isfinite(time)
        if ok:
            self.latest[SIDESLIP] = Sample(sideslip, time, True)
        else:
            self.counters.invalid[SIDESLIP] += 1
        return ok

    def sideslip_at(self, now: float) -> float | None:
        """The sideslip where a fresh one is known (inputs.imu_timeout_s), else
        None (symmetric flight is the model's assumption, not a measurement)."""
        sample = self.latest[SIDESLIP]
        return sample.value if sample.valid and sample.age(now) <= self._imu_timeout else None

    def velocity_sample(self, time: float, climb_rate: float) -> bool:
        """The climb rate [m/s, up positive], from a local level frame's
        velocity (ENU z, or minus NED's down)."""
        ok = math.isfinite(climb_rate) and abs(climb_rate) < 100.0 and math.isfinite(time)
        if ok:
            self.latest[CLIMB] = Sample(climb_rate, time, True)
        else:
            self.counters.invalid[CLIMB] += 1
        return ok

    def accel_sample(self, time: float, x: float, y: float, z: float) -> bool:
        """The accelerometer's specific force [m/s^2] in body axes (REP 103,
        x forward, z up; REP 145: +g up at rest). Its mean over each whole
        cycle flown with a locked tracker and fresh inputs, times the mass,
        is the measured aerodynamic force (the IMU near the centre of
        gravity); it checks the model and calibrates it."""
        ok = (math.isfinite(x + y + z) and math.isfinite(time)
              and max(abs(x), abs(y), abs(z)) < 50 * STANDARD_GRAVITY)
        if not ok:
            self.counters.invalid[ACCEL] += 1
            return False
        self.latest[ACCEL] = Sample((x, y, z), time, True)
        estimate = self.last_estimate
        if (estimate is None or not self.estimating(time)
                or estimate.flap.state is not TrackerState.LOCKED):
            self._accelerations.clear()  # only whole valid cycles count
            return True
        self._accelerations.add(time, (x, z))
        period = 1.0 / estimate.cycle_kinematics.frequency_hz
        if time - self._last_cycle_end < period:
            return True
        mean = self._accelerations.mean(period)
        if mean is None:
            return True
        self._last_cycle_end = time
        mass = self.cfg.mass.weight_kg
        self._measured_mean = (mass * mean[0], mass * mean[1])
        self._measured_at = time
        q = 0.5 * estimate.density * estimate.airspeed**2
        if self.cycles is not None:
            electrical = self._electrical.mean(period) if self._electrical_fresh(time) else None
            self.cycles.append(CycleRecord(
                time, self._measured_mean[0], self._measured_mean[1], estimate.cycle.thrust,
                estimate.cycle.lift, q, estimate.angle_of_attack, estimate.cycle.power_mech,
                estimate.airspeed, estimate.cycle_kinematics.frequency_hz,
                math.nan if electrical is None else electrical[0]))
        self.calibration.update(self._measured_mean, estimate.cycle.thrust,
                                estimate.cycle.lift, q, estimate.angle_of_attack, period)
        return True

    def battery_sample(self, time: float, voltage: float, current: float) -> bool:
        """The battery's voltage [V] and the current drawn [A]: their product
        is the drive's electrical power, averaged over each cycle for
        ``identify`` (its efficiency and idle draw)."""
        ok = (math.isfinite(voltage) and math.isfinite(current) and math.isfinite(time)
              and 0.0 < voltage < 1000.0 and abs(current) < 1000.0)
        if not ok:
            self.counters.invalid[BATTERY] += 1
            return False
        self.latest[BATTERY] = Sample((voltage, current), time, True)
        self._electrical.add(time, (voltage * current,))
        return True

    def _electrical_fresh(self, now: float) -> bool:
        return self.latest[BATTERY].valid and self.latest[BATTERY].age(now) <= self._imu_timeout

    def air_data_sample(self, time: float, pressure_pa: float | None = None,
                        temperature_c: float | None = None) -> bool:
        ok = True
        for kind, value, low, high in ((PRESSURE, pressure_pa, 1e3, 2e5),
                                       (TEMPERATURE, temperature_c, -90.0, 90.0)):
            if value is None:
                continue
            if math.isfinite(value) and low < value < high:
                self.latest[kind] = Sample(value, time, True)
            else:
                ok = False
                self.counters.invalid[kind] += 1
        return ok

    # -- what the other inputs say now ---------------------------------------

    def attitude_pitch_at(self, now: float) -> tuple[float, bool]:
        """Attitude pitch from the imu when fresh, else the configured theta_a."""
        if self.pitch.valid and self.pitch.age(now) <= self._imu_timeout:
            return self.pitch.value, True
        return self._default_incidence, False

    def climb_fresh(self, now: float) -> bool:
        return self.climb.valid and self.climb.age(now) <= self._velocity_timeout

    def flight_path_at(self, now: float, airspeed: float) -> tuple[float, bool]:
        """The flight-path angle gamma from a fresh climb rate, else 0
        (level flight assumed)."""
        if self.climb_fresh(now):
            return flight_path_angle(self.climb.value, airspeed), True
        return 0.0, False

    def angle_of_attack_at(self, now: float, airspeed: float) -> tuple[float, float]:
        """theta_a, the flapping axis against the free stream, and gamma:
        attitude pitch minus the flight-path angle while the imu is fresh;
        else the configured kinematics.body_pitch_deg, which is theta_a."""
        pitch, measured = self.attitude_pitch_at(now)
        gamma, _ = self.flight_path_at(now, airspeed)
        return (pitch - gamma if measured else pitch), gamma

    def density_at(self, now: float) -> tuple[float, bool]:
        """Density from pressure and temperature when both are fresh."""
        timeout = self._air_data_timeout
        if (self.pressure.valid and self.temperature.valid
                and self.pressure.age(now) <= timeout
                and self.temperature.age(now) <= timeout):
            return density_from_air_data(self.pressure.value, self.temperature.value), True
        return self._default_density, False

    def _model_for(self, density: float):
        tol = self._cycle_tolerance
        if self._model is None or abs(density / self._density_of_model - 1) > tol:
            self._model = model_from_config(self.cfg, density=density)
            self._density_of_model = density
            self._cycle_key = None
        return self._model

    # -- the clock: flap samples ---------------------------------------------

    def flap_sample(self, time: float, angle: float) -> Estimate | Refusal:
        """Take one flap-angle sample: the estimator's clock.

        Args:
            time: the sample's stamp [s], on the clock of the other inputs.
            angle: the flap angle [rad], tip up positive.

        Returns:
            An :class:`Estimate` at ``time``: the tracked flapping, the
            instant's forces [N] and power [W] from the tracked waveform, and
            the cycle means at the tracked stroke; or a :class:`Refusal` with
            the reasons when none can be trusted (sample rejected, tracker not
            locked, airspeed invalid or stale, a non-finite model result).
            Never raises on bad input.
        """
        self.counters.flap_samples += 1
        if math.isfinite(time):
            self.rates["flap"].note(time)
            # Gaps between the samples that came, rejected ones too: a
            # rejected sample is no missing one.
            self._count_missing(time - self._last_flap_time)
            self._last_flap_time = time
        flap = self.tracker.update(time, angle)
        if flap is None:
            self.counters.rejected_flap += 1
            return self._refuse(time, [(REJECTED, "flap sample rejected (not finite, beyond "
                                                  "+-90 deg, a time stamp that does not "
                                                  "advance, or implausibly far from the "
                                                  "tracked stroke)")])
        interval = time - self.flap.time  # since the last accepted sample
        self.latest[FLAP] = Sample(angle, time, True)
        self.last_flap_estimate = flap
        reasons = []
        if flap.state in (TrackerState.ACQUIRING, TrackerState.TRACKING):
            self._averaged = None
            reasons.append((NOT_LOCKED, f"tracker {flap.state.value}: not locked on the "
                                        "flapping yet"))
        if not self.airspeed.valid:
            reasons.append((INVALID_AIRSPEED,
                            f"airspeed invalid ({float(self.airspeed.value)!r} m/s)")
                           if math.isfinite(self.airspeed.time)
                           else (NO_AIRSPEED, "no airspeed yet"))
        elif self.airspeed.age(time) > self._airspeed_timeout:
            reasons.append((STALE_AIRSPEED,
                            f"airspeed stale ({self.airspeed.age(time):.2f} s old)"))
        if reasons:
            return self._refuse(time, reasons)

        U = self.airspeed.value
        incidence, gamma = self.angle_of_attack_at(time, U)
        density, _ = self.density_at(time)
        try:
            return self._estimate(time, flap, interval, U, incidence, gamma, density)
        except (ArithmeticError, ValueError) as exc:
            # Inputs each within range whose combination the model cannot
            # take: no estimate, with the reason, never an exception.
            self.counters.model_failures += 1
            return self._refuse(time, [(MODEL_FAILURE, "the model failed at the tracked "
                                                       f"kinematics ({type(exc).__name__})")])

    def _count_missing(self, interval: float) -> None:
        """Samples that did not come: a gap of more than 1.5 of the flap
        source's usual intervals (its median over the last seconds, kept per
        cycle of the rate meter) counts the samples it should have held (a
        sample dropped on the way, or by a busy machine, is said)."""
        usual = self._usual_interval
        if usual > 0.0 and 1.5 * usual < interval < self.tracker.settings.max_gap_s:
            self.counters.missing_flap += round(interval / usual) - 1
        self._intervals_seen += 1
        if self._intervals_seen % 64 == 0:  # the usual interval, now and then
            rate = self.rates["flap"].rate()
            self._usual_interval = 1.0 / rate if rate > 0.0 else 0.0

    def _estimate(self, time: float, flap: FlapEstimate, interval: float, U: float,
                  incidence: float, gamma: float, density: float) -> Estimate | Refusal:
        model = self._model_for(density)
        gliding = flap.state is TrackerState.GLIDING
        cycle = self._cycle_at(model, flap, interval, U, incidence, gliding)
        if gliding:
            state = KinematicState(flap.flap_angle, 0.0, 0.0, 0.0, 0.0, 0.0, U, incidence, 0.0)
        else:
            # Twist is not measured: it follows the configured twist gradient and
            # phase relative to the tracked flap phase (Eq. 3). The reduced
            # frequency is the flapping's: that of the current cycle.
            omega = 2 * math.pi * flap.frequency_hz
            twist_phase = flap.phase + self._twist_phase
            sin_w, cos_w = math.sin(twist_phase), math.cos(twist_phase)
            th0 = self._twist_gradient_amplitude
            state = KinematicState(flap.flap_angle, flap.flap_rate, flap.flap_accel,
                                   th0 * sin_w, th0 * omega * cos_w,
                                   -th0 * omega * omega * sin_w, U, incidence,
                                   self._cycle_kinematics_used.frequency_hz)
        instant = None if self.defer_instants else model.instant(state)
        if not ((instant is None or math.isfinite(instant.lift + instant.thrust
                                                  + instant.power_mech))
                and math.isfinite(cycle.lift + cycle.thrust + cycle.power_mech)):
            return self._refuse(time, [(MODEL_FAILURE, NON_FINITE)])
        self.counters.estimates += 1
        kinematics = self._cycle_kinematics_used
        calibration = self.calibration.state
        # Only a trusted fit scales what is published; a refused one falls
        # back to the model, and the calibration status says why.
        applied = self._lift_scale_applied and calibration.trusted
        scale = calibration.lift_factor if applied else 1.0
        # The accelerometer's latest cycle, while it is of the current flapping.
        measured = (self._measured_mean if flap.state is TrackerState.LOCKED
                    and time - self._measured_at <= 2.0 / kinematics.frequency_hz else None)
        self.last_estimate = Estimate(
            time=time, flap=flap, airspeed=U, angle_of_attack=incidence, flight_path=gamma,
            density=density, instant=instant, cycle=cycle,
            reduced_frequency=math.pi * kinematics.frequency_hz * self._root_chord / U,
            cycle_kinematics=kinematics,
            instant_forces=(None if instant is None
                            else Forces.of(instant.thrust, scale * instant.lift, incidence)),
            deferred=None if instant is not None else (model, state),
            mean_forces=self._mean_forces(cycle, scale, incidence), measured_mean=measured,
            calibration=calibration, lift_scale=scale, weight_n=self.calibration.weight_n,
            lift_factor_applied=applied,
            power_electrical=drive_power(*self._drive, cycle.power_mech))
        self.last_refusal = None
        return self.last_estimate

    def _mean_forces(self, cycle: CycleResult, scale: float, angle: float) -> Forces:
        """The cycle's forces in both frames, kept while the cycle, the lift
        scale and the angle stay (they change far less often than samples
        come)."""
        key = self._mean_key
        if key is None or key[0] is not cycle or key[1] != scale or key[2] != angle:
            self._mean_key = (cycle, scale, angle)
            self._mean_forces_kept = Forces.of(cycle.thrust, scale * cycle.lift, angle)
        return self._mean_forces_kept

    def _refuse(self, time: float, reasons: list[tuple[str, str]]) -> Refusal:
        """No estimate, for these (kind, text) reasons: each kind counted."""
        self.counters.refused += 1
        for kind, _ in reasons:
            self.counters.refusals[kind] += 1
        self.last_refusal = Refusal(time, [text for _, text in reasons],
                                    [kind for kind, _ in reasons])
        return self.last_refusal

    def _cycle_kinematics(self, flap: FlapEstimate, interval: float) -> list[float]:
        """Frequency, amplitude, mean flap angle and harmonic coefficients of
        the current cycle: the tracked values averaged over about one period
        (a cycle mean refers to a cycle, and net thrust is steep in frequency:
        near Table 3's point a 0.3 % frequency error is a 2 % thrust error),
        with the average's lag on a frequency ramp (one period times the
        rate) taken out of the frequency where the rate is significant (three
        sigmas: in steady flapping the rate is noise, and adding it would
        only add noise to the frequency)."""
        values = (flap.frequency_hz, flap.amplitude, flap.mean_angle, *flap.harmonics)
        averaged = self._averaged
        if averaged is None or len(averaged) != len(values):
            averaged = self._averaged = list(values)
        else:
            cycles = interval * flap.frequency_hz
            weight = min(1.0, cycles)  # time constant: one period
            averaged[0] += weight * (values[0] - averaged[0])
            # The stroke's shape over STROKE_AVERAGE_CYCLES: near stall the
            # cycle means step with each strip-instant that changes its flow
            # state, and the filter's amplitude noise would move them.
            weight = min(1.0, cycles / STROKE_AVERAGE_CYCLES)
            for i in range(1, len(values)):
                averaged[i] += weight * (values[i] - averaged[i])
        current = averaged[:]
        rate = flap.frequency_rate_hz_per_s
        if abs(rate) > 3.0 * flap.frequency_rate_sigma_hz_per_s:
            current[0] += rate / flap.frequency_hz
        # A harmonic within three sigmas of its noise is not told from noise,
        # and a spurious one moves the thrust: it counts as none.
        floor = 3.0 * flap.harmonic_sigma
        for i in range(3, len(current), 2):
            if math.hypot(current[i], current[i + 1]) < floor:
                current[i] = current[i + 1] = 0.0
        return current

    def _cycle_at(self, model, flap: FlapEstimate, interval: float, U: float, incidence: float,
                  gliding: bool) -> CycleResult:
        """The cycle at the tracked stroke (harmonics included), evaluated
        again only when it has moved by more than the cycle tolerance since
        the last time."""
        if gliding:
            self._averaged = None
            stroke = [0.0, 0.0, flap.mean_angle]
        else:
            stroke = self._cycle_kinematics(flap, interval)
        key = (gliding, U, incidence, *stroke)
        if self._cycle_key is not None and self._close(self._cycle_key, key):
            return self._cycle
        frequency, amplitude, mean = stroke[:3]
        harmonics = tuple(h for h in stroke_harmonics(stroke[3:]) if h[1] > 0.0)
        self._cycle_kinematics_used = CycleKinematics(
            frequency, U, amplitude, self._twist_gradient_amplitude, incidence, self._twist_phase,
            flap_mean=mean, flap_harmonics=harmonics)
        self._cycle = model.cycle(self._cycle_kinematics_used, self._n_time_steps)
        self._cycle_key = key
        self.counters.cycle_evaluations += 1
        return self._cycle

    def _close(self, old: tuple, new: tuple) -> bool:
        """Within the cycle tolerance: relative for frequency, amplitude and
        airspeed; absolute, in radians (0.29 deg at 0.005), for the angles; and
        for the relative coefficients of harmonic k, the tolerance over k (a
        harmonic's velocities, which make the thrust, grow with k)."""
        tol = self._cycle_tolerance
        if len(old) != len(new) or old[0] != new[0]:
            return False
        _, airspeed, incidence, frequency, amplitude, mean = new[:6]
        if not (abs(frequency - old[3]) <= tol * old[3]
                and abs(amplitude - old[4]) <= tol * old[4]
                and abs(airspeed - old[1]) <= tol * old[1]
                and abs(incidence - old[2]) <= tol and abs(mean - old[5]) <= tol):
            return False
        for i in range(6, len(new)):
            if abs(new[i] - old[i]) * (i // 2 - 1) > tol:  # i // 2 - 1: the order k
                return False
        return True

    # -- what the diagnostics read (orni_aero.onboard.diagnostics) -------------

    def predicted_body_force(self, estimate: Estimate) -> tuple[float, float]:
        """The uncalibrated model's cycle-mean aerodynamic force on the whole
        aircraft in body axes [N]: the wings' plus the body drag 0.5*rho*U^2*CdA
        along the air flow at the configured drag area. Never the calibrated
        one: a check of the model against the accelerometer that used the
        fit from that accelerometer would compare the model with itself."""
        q = 0.5 * estimate.density * estimate.airspeed**2
        angle = estimate.angle_of_attack
        wings_x, wings_z = body_force(estimate.cycle.thrust, estimate.cycle.lift, angle)
        drag_x, drag_z = body_drag_force(q, self.cfg.body.drag_area_m2, angle)
        return wings_x + drag_x, wings_z + drag_z

    def snapshot(self, now: float) -> EstimatorSnapshot:
        """What the diagnostics read, at ``now``, as a read-only copy."""
        estimate = self.last_estimate
        heard = {kind: math.isfinite(sample.age(now)) for kind, sample in self.latest.items()}
        return EstimatorSnapshot(
            now=now, cfg=self.cfg, latest=dict(self.latest),
            rates={name: meter.rate(now) for name, meter in self.rates.items()},
            imu_fresh=self.attitude_pitch_at(now)[1], air_data_fresh=self.density_at(now)[1],
            sideslip=self.sideslip_at(now),
            climb_fresh=self.climb_fresh(now),
            imu_heard=heard[ATTITUDE], air_data_heard=heard[PRESSURE] or heard[TEMPERATURE],
            climb_heard=heard[CLIMB],
            # The counts as of now (their Counters copied: the estimator goes on).
            counters=dataclasses.replace(self.counters, invalid=Counter(self.counters.invalid),
                                         refusals=Counter(self.counters.refusals)),
            tracker_restarts=self.tracker.restarts,
            last_flap_estimate=self.last_flap_estimate, last_estimate=estimate,
            last_refusal=self.last_refusal,
            predicted_body_force=(None if estimate is None
                                  else self.predicted_body_force(estimate)),
            calibration=self.calibration.state, weight_n=self.calibration.weight_n,
            estimating=self.estimating(now))

    def estimating(self, now: float) -> bool:
        """Estimates are being made: the latest flap sample gave one, and its
        stamp is not older than the flap error timeout at ``now``."""
        return (self.last_estimate is not None and self.last_refusal is None
                and now - self.flap.time <= self._flap_error_timeout)


def complete_instants(estimates: list[Estimate], counters: Counters) -> list[Estimate | Refusal]:
    """The deferred instants of ``estimates`` evaluated at once (by model:
    ``StripModel.instants``), each estimate completed as
    :meth:`AeroEstimator._estimate` would have made it; one whose instant is
    not finite becomes the Refusal it would have been, ``counters`` amended."""
    by_model: dict[int, list[int]] = {}
    for i, estimate in enumerate(estimates):
        by_model.setdefault(id(estimate.deferred[0]), []).append(i)
    out: list[Estimate | Refusal] = list(estimates)
    for index in by_model.values():
        model = estimates[index[0]].deferred[0]
        for i, instant in zip(index, model.instants([estimates[i].deferred[1] for i in index]),
                              strict=True):
            estimate = estimates[i]
            estimate.deferred = None
            if not math.isfinite(instant.lift + instant.thrust + instant.power_mech):
                counters.estimates -= 1
                counters.refused += 1
                counters.refusals[MODEL_FAILURE] += 1
                out[i] = Refusal(estimate.time, [NON_FINITE], [MODEL_FAILURE])
                continue
            estimate.instant = instant
            estimate.instant_forces = Forces.of(instant.thrust,
                                                estimate.lift_scale * instant.lift,
                                                estimate.angle_of_attack)
    return out


#: Each input kind's AeroEstimator method and its value as the method's
#: arguments after the time (the inputs' table, onboard/inputs.py).
_INPUT_METHODS = {i.kind: (getattr(AeroEstimator, i.estimator_method), i.arguments)
                  for i in INPUTS}
