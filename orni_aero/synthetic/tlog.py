# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Synthetic .tlog flight logs of an ornithopter with known kinematics.

A .tlog is a sequence of records, each an 8-byte big-endian microsecond Unix
time stamp followed by one MAVLink packet (pymavlink's encoder). The vehicle
announces itself as MAV_TYPE_FLAPPING_WING and sends ATTITUDE (50 Hz),
VFR_HUD and SCALED_PRESSURE (10 Hz), SCALED_IMU (about 50 Hz), HEARTBEAT
(1 Hz) and the flap source at
``flap_rate_hz``: SERVO_OUTPUT_RAW (through the servo calibration),
NAMED_VALUE_FLOAT in rad, or RPM of the drive motor.
"""

from __future__ import annotations

import dataclasses
import struct

import numpy as np

from orni_aero.aircraft import kinematics_from_config, model_from_config
from orni_aero.config import Config, harmonic_triples, parse_flap_source
from orni_aero.flap_angles import flap_encoder
from orni_aero.flap_sources import FLAP_SOURCES
from orni_aero.onboard.events import (
    ACCEL,
    AIRSPEED,
    ATTITUDE,
    BATTERY,
    CLIMB,
    PRESSURE,
    TEMPERATURE,
)
from orni_aero.onboard.inputs import mavlink_message, written_carrier
from orni_aero.report import atomic_open
from orni_aero.synthetic.flight import (
    Segment,
    SyntheticFlight,
    shaft_power,
    specific_force,
    synthesize,
)

#: The built-in test flight (make-log's, and the tests'): steady flapping at
#: Table 3's point, a frequency step with an airspeed change, a climb, a
#: gliding descent, and flapping again in a shallow descent. Table 3's point
#: does not trim the default aircraft (its lift is about 0.63 of the weight);
#: ``orni-aero demo`` flies :func:`trimmed_flight` instead. body_pitch_deg is
#: the angle of attack theta_a; the attitude pitch is theta_a + the flight path.
DEMO_FLIGHT = (
    Segment(5.0, (4.0, 4.0), (7.0, 7.0), body_pitch_deg=4.0),
    Segment(3.0, (4.0, 5.5), (7.0, 8.5), body_pitch_deg=4.0),
    Segment(4.0, (5.5, 5.5), (8.5, 8.5), body_pitch_deg=3.0, flight_path_deg=8.0),
    Segment(3.0, (0.0, 0.0), (8.5, 7.5), body_pitch_deg=2.0, glide_dihedral_deg=6.0,
            flight_path_deg=-6.0),
    Segment(5.0, (4.0, 4.0), (7.5, 7.0), body_pitch_deg=4.0, flight_path_deg=-3.0),
)
#: The demo's airspeed unless ``--airspeed`` [m/s]: the default aircraft
#: trims from about 8.5 m/s up; at Table 3's 7 m/s its thrust cannot meet the
#: body drag while its lift meets the weight (with its configured twist).
DEMO_AIRSPEED_M_S = 9.0
#: The demo flight's departures from its trim: the frequency step [Hz] and
#: the airspeed it brings [m/s], the climb's flight path and the glide's [deg].
#: The climb's body pitch below the trim's [deg] (at the faster point the
#: wing needs less angle of attack for the weight).
DEMO_STEP_HZ, DEMO_STEP_M_S, DEMO_CLIMB_PITCH_DEG = 1.5, 1.5, 1.0
DEMO_GLIDE_DEG = -6.0


def demo_climb_point(frequency_hz: float, airspeed_m_s: float, body_pitch_deg: float
                     ) -> tuple[float, float, float]:
    """The frequency, airspeed and body pitch the demo climbs at, from the
    trim's."""
    return (frequency_hz + DEMO_STEP_HZ, airspeed_m_s + DEMO_STEP_M_S,
            body_pitch_deg - DEMO_CLIMB_PITCH_DEG)


def trimmed_flight(frequency_hz: float, airspeed_m_s: float, flap_amplitude_deg: float,
                   body_pitch_deg: float, climb_deg: float) -> tuple[Segment, ...]:
    """The demo flight about a trim (cycle-mean lift = weight, thrust = body
    drag, level; ``orni-aero demo`` takes it from the design module): cruise
    at the trim, a step to :func:`demo_climb_point`'s frequency and airspeed,
    a climb there at ``climb_deg`` (the demo sizes it by the excess thrust),
    a gliding descent back to the trim's airspeed, and cruise at the trim
    again. The demo's summary says how far from trim each segment flies."""
    f, u, a, pitch = frequency_hz, airspeed_m_s, flap_amplitude_deg, body_pitch_deg
    fast_f, fast_u, climb_pitch = demo_climb_point(f, u, pitch)
    return (
        Segment(5.0, (f, f), (u, u), a, body_pitch_deg=pitch, label="cruise at trim"),
        Segment(3.0, (f, fast_f), (u, fast_u), a, body_pitch_deg=pitch,
                label=f"step to {fast_f:.3g} Hz, {fast_u:.3g} m/s"),
        Segment(4.0, (fast_f, fast_f), (fast_u, fast_u), a, body_pitch_deg=climb_pitch,
                flight_path_deg=climb_deg, label=f"climb at {climb_deg:.2g} deg"),
        Segment(3.0, (0.0, 0.0), (fast_u, u), a, body_pitch_deg=2.0, glide_dihedral_deg=6.0,
                flight_path_deg=DEMO_GLIDE_DEG, label=f"glide at {DEMO_GLIDE_DEG:g} deg"),
        Segment(5.0, (f, f), (u, u), a, body_pitch_deg=pitch, label="cruise at trim"),
    )


def describe_flight(segments) -> str:
    """One line on a flight's segments, for the demo's and make-log's output."""
    return ", ".join(f"{s.label or ('glide' if s.gliding else 'flapping')} "
                     f"({s.duration_s:g} s)" for s in segments)


#: Accelerometer samples (SCALED_IMU) per second, about.
IMU_RATE_HZ = 50.0
#: Accelerometer noise, 1 sigma [m/s^2] (vibration of a flapping airframe).
IMU_NOISE = 0.05
START_TIME = 1.8e9  # Unix seconds of the first record (2027)
SEA_LEVEL_HPA, SEA_LEVEL_C = 1013.25, 15.0


def with_stroke(segments, cfg: Config) -> tuple[Segment, ...]:
    """The segments flown with the configured stroke shape: mean flap angle
    and harmonics (kinematics.flap_mean_deg, kinematics.flap_harmonics), so
    that a synthetic flight can fly a crank-rocker's stroke."""
    k = cfg.kinematics
    harmonics = harmonic_triples(k.flap_harmonics)
    return tuple(segment if segment.gliding else
                 dataclasses.replace(segment, flap_mean_deg=k.flap_mean_deg,
                                     flap_harmonics=harmonics)
                 for segment in segments)


#: SYS_STATUS a second, and the noise of its current [A] (1 sigma).
BATTERY_RATE_HZ, BATTERY_CURRENT_NOISE_A = 10.0, 0.01


def battery(flight, cfg: Config, configured, rng) -> list[tuple[float, float, float]]:
    """(time, voltage [V], current [A]) of a truth drive
    (synthetic.drive_efficiency, synthetic.idle_power_w) at a battery of
    synthetic.battery_voltage_v: the electrical power is the model's
    cycle-mean shaft power at the flight's true kinematics of the moment (a
    current sensor filters the stroke's ripple) over the efficiency, plus the
    idle draw, with the sensor's noise."""
    s = cfg.synthetic
    times = np.arange(0.5, float(flight.time[-1]), 1.0 / BATTERY_RATE_HZ)
    power = shaft_power(flight, model_from_config(cfg), configured, times,
                        cfg.model.n_time_steps)
    electrical = power / s.drive_efficiency + s.idle_power_w
    current = electrical / s.battery_voltage_v + BATTERY_CURRENT_NOISE_A * rng.standard_normal(
        times.size)
    return [(float(t), s.battery_voltage_v, float(i)) for t, i in zip(times, current,
                                                                      strict=True)]


def write_tlog(path: str, cfg: Config, segments=None, flap_source: str = "servo:1",
               flap_rate_hz: float = 100.0, noise_deg: float = 0.3, seed: int = 0,
               system_id: int = 1) -> SyntheticFlight:
    """Write the flight (by default the demo flight with the configured
    stroke, :func:`with_stroke`); returns the synthetic flight (truth) at the
    flap samples, with times relative to the first record.

    The accelerometer (SCALED_IMU, FRD, mG) reads a truth aircraft that
    differs from the model by ``synthetic.lift_factor`` and
    ``synthetic.drag_area_m2``; ATTITUDE gives theta_a + gamma, VFR_HUD the
    airspeed and the climb rate U*sin(gamma)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    kind, arg = parse_flap_source(flap_source)
    if segments is None:
        segments = with_stroke(DEMO_FLIGHT, cfg)
    flight = synthesize(list(segments), rate_hz=flap_rate_hz, jitter=0.05,
                        noise_deg=noise_deg, seed=seed)
    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=1)
    records: list[tuple[float, bytes]] = []

    def add(t: float, msg) -> None:
        records.append((t, msg))

    duration = float(flight.time[-1])

    def truth(t: float, values: np.ndarray) -> float:
        return float(np.interp(t, flight.time, values))

    for t in np.arange(0.0, duration, 1.0):
        add(t, mav.heartbeat_encode(mavlink2.MAV_TYPE_FLAPPING_WING,
                                    mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                    mavlink2.MAV_STATE_ACTIVE))
    # What the flight gives of each input, at the times its message is sent;
    # the messages and their fields are the inputs table's (each input's
    # first MAVLink carrier that writes: inputs.written_carrier).
    samples: dict[str, list[tuple[float, object]]] = {
        ATTITUDE: [(t, (0.0, truth(t, flight.attitude_pitch), 0.0))
                   for t in np.arange(0.0, duration, 0.02)]}
    air_times = np.arange(0.0, duration, 0.1)
    samples[AIRSPEED] = [(t, truth(t, flight.airspeed)) for t in air_times]
    samples[CLIMB] = [(t, truth(t, flight.climb_rate)) for t in air_times]
    samples[PRESSURE] = [(t, 100.0 * SEA_LEVEL_HPA) for t in air_times]
    samples[TEMPERATURE] = [(t, SEA_LEVEL_C) for t in air_times]
    every = max(1, int(round(flap_rate_hz / IMU_RATE_HZ)))
    configured = kinematics_from_config(cfg)
    times, xs, zs = specific_force(
        flight, model_from_config(cfg), configured.twist_gradient_amplitude,
        configured.twist_phase, cfg.mass.weight_kg, cfg.synthetic.lift_factor,
        cfg.synthetic.drag_area_m2, every)
    rng = np.random.default_rng(seed + 1)
    xs = xs + IMU_NOISE * rng.standard_normal(xs.size)
    zs = zs + IMU_NOISE * rng.standard_normal(zs.size)
    samples[ACCEL] = [(t, (x, 0.0, z)) for t, x, z in zip(times, xs, zs, strict=True)]
    if cfg.synthetic.drive_efficiency > 0:
        samples[BATTERY] = [(t, (voltage, current))
                            for t, voltage, current in battery(flight, cfg, configured, rng)]
    messages: dict[tuple[str, float], dict] = {}  # (message, time) -> {kind: value}
    for input_kind, values in samples.items():
        message = written_carrier(input_kind).message
        for t, value in values:
            messages.setdefault((message, float(t)), {})[input_kind] = value
    for (message, t), values in messages.items():
        add(t, mavlink_message(mavlink2, message, t, values))
    source = FLAP_SOURCES[kind]
    raw_value = flap_encoder(cfg, source)
    for t, angle, frequency in zip(flight.time, flight.flap_angle, flight.frequency_hz,
                                   strict=True):
        add(t, source.encode(mav, float(t), raw_value(float(angle), float(frequency)), arg))
    records.sort(key=lambda r: r[0])
    with atomic_open(path, "wb") as f:
        for t, msg in records:
            f.write(struct.pack(">Q", int((START_TIME + t) * 1e6)) + msg.pack(mav))
    return flight
