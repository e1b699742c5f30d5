# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Synthetic flights with known kinematics, for tests, benchmarks and the demo.

A flight is a list of segments; within a segment the flap frequency and the
airspeed change linearly, and the flap phase is the exact integral of the
frequency. The stroke is the fundamental with harmonics, as the model takes
it (:func:`orni_aero.aero.model.flap_stroke`). A segment with zero frequency
at both ends is a glide: the wing holds ``glide_dihedral_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orni_aero.aero.frames import body_drag_force, body_force
from orni_aero.aero.model import flap_stroke


@dataclass(frozen=True)
class Segment:
    duration_s: float
    frequency_hz: tuple[float, float] = (4.0, 4.0)   # at start, at end
    airspeed_m_s: tuple[float, float] = (7.0, 7.0)
    flap_amplitude_deg: float = 30.0
    flap_mean_deg: float = 0.0
    #: theta_a, the flapping axis against the free stream (the angle of attack).
    body_pitch_deg: float = 4.0
    glide_dihedral_deg: float = 5.0
    #: gamma, the flight path against the horizontal (climb positive): the
    #: attitude pitch is theta_a + gamma, the climb rate U*sin(gamma).
    flight_path_deg: float = 0.0
    #: (k, h_k, p_k_deg): beta = m + A*(sin(phase) + sum h_k*sin(k*phase + p_k)).
    flap_harmonics: tuple[tuple[int, float, float], ...] = ()
    #: What the segment is, for a summary ("cruise at trim", "glide").
    label: str = ""

    @property
    def gliding(self) -> bool:
        return self.frequency_hz == (0.0, 0.0)


@dataclass
class SyntheticFlight:
    """Sample times and the true and measured signals at them."""

    time: np.ndarray
    flap_angle: np.ndarray        # measured (with noise) [rad]
    true_flap_angle: np.ndarray   # [rad]
    phase: np.ndarray             # true flap phase of the fundamental
    frequency_hz: np.ndarray      # true
    amplitude: np.ndarray         # true [rad]; 0 while gliding
    mean: np.ndarray              # true mean flap angle [rad]
    airspeed: np.ndarray          # [m/s]
    axis_incidence: np.ndarray        # theta_a [rad]
    gliding: np.ndarray           # bool
    flight_path: np.ndarray = None  # gamma [rad]
    segment: np.ndarray = None      # index of each sample's segment
    segments: tuple = ()

    @property
    def attitude_pitch(self) -> np.ndarray:
        """What an attitude sensor shows: theta_a + gamma [rad]."""
        return self.axis_incidence + self.flight_path

    @property
    def climb_rate(self) -> np.ndarray:
        """U*sin(gamma) [m/s]."""
        return self.airspeed * np.sin(self.flight_path)


def sample_times(duration_s: float, rate_hz: float, jitter: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Sample times at ``rate_hz`` with each interval off by up to
    ``jitter`` of its nominal length (uniformly)."""
    n = int(duration_s * rate_hz)
    steps = (1.0 + jitter * rng.uniform(-1.0, 1.0, n)) / rate_hz
    return np.cumsum(steps)


def synthesize(segments: list[Segment], rate_hz: float = 200.0, jitter: float = 0.05,
               noise_deg: float = 0.5, seed: int = 0, phase0: float = 0.3) -> SyntheticFlight:
    rng = np.random.default_rng(seed)
    total = sum(s.duration_s for s in segments)
    t = sample_times(total, rate_hz, jitter, rng)
    t = t[t < total]
    n = t.size
    out = {name: np.zeros(n) for name in ("true", "phase", "freq", "amp", "mean", "speed",
                                          "pitch", "path")}
    segment_of = np.zeros(n, dtype=int)
    gliding = np.zeros(n, dtype=bool)
    start, phase_start = 0.0, phase0
    for index, seg in enumerate(segments):
        inside = (t >= start) & (t < start + seg.duration_s)
        segment_of[inside] = index
        out["path"][inside] = math.radians(seg.flight_path_deg)
        tau = t[inside] - start
        f0, f1 = seg.frequency_hz
        rate = (f1 - f0) / seg.duration_s
        phase = phase_start + 2 * math.pi * (f0 * tau + 0.5 * rate * tau**2)
        u0, u1 = seg.airspeed_m_s
        out["speed"][inside] = u0 + (u1 - u0) * tau / seg.duration_s
        out["pitch"][inside] = math.radians(seg.body_pitch_deg)
        out["freq"][inside] = f0 + rate * tau
        out["phase"][inside] = phase % (2 * math.pi)
        if seg.gliding:
            out["true"][inside] = math.radians(seg.glide_dihedral_deg)
            out["mean"][inside] = math.radians(seg.glide_dihedral_deg)
            gliding[inside] = True
        else:
            amp, mean = math.radians(seg.flap_amplitude_deg), math.radians(seg.flap_mean_deg)
            harmonics = tuple((k, h, math.radians(p)) for k, h, p in seg.flap_harmonics)
            out["true"][inside] = flap_stroke(phase, amp, 0.0, mean, harmonics)[0]
            out["amp"][inside], out["mean"][inside] = amp, mean
        phase_start += 2 * math.pi * (f0 * seg.duration_s + 0.5 * rate * seg.duration_s**2)
        start += seg.duration_s
    noise = math.radians(noise_deg) * rng.standard_normal(n)
    return SyntheticFlight(time=t, flap_angle=out["true"] + noise, true_flap_angle=out["true"],
                           phase=out["phase"], frequency_hz=out["freq"], amplitude=out["amp"],
                           mean=out["mean"], airspeed=out["speed"], axis_incidence=out["pitch"],
                           gliding=gliding, flight_path=out["path"], segment=segment_of,
                           segments=tuple(segments))


def _state_at(flight: SyntheticFlight, i: int, twist_gradient: float, twist_phase: float):
    """The true kinematic state of the flight's ``i``-th sample."""
    from orni_aero.aero.model import KinematicState

    segment = flight.segments[flight.segment[i]]
    speed, angle = float(flight.airspeed[i]), float(flight.axis_incidence[i])
    if flight.gliding[i]:
        return KinematicState(float(flight.true_flap_angle[i]), 0.0, 0.0, 0.0, 0.0, 0.0,
                              speed, angle, 0.0)
    omega = 2 * math.pi * float(flight.frequency_hz[i])
    harmonics = tuple((k, h, math.radians(p)) for k, h, p in segment.flap_harmonics)
    beta, rate, accel = flap_stroke(float(flight.phase[i]), float(flight.amplitude[i]),
                                    omega, float(flight.mean[i]), harmonics)
    twist = float(flight.phase[i]) + twist_phase
    return KinematicState(float(beta), float(rate), float(accel),
                          twist_gradient * math.sin(twist),
                          twist_gradient * omega * math.cos(twist),
                          -twist_gradient * omega**2 * math.sin(twist), speed, angle,
                          omega / (2 * math.pi))


def shaft_power(flight: SyntheticFlight, model, kinematics, times: np.ndarray,
                n_time_steps: int) -> np.ndarray:
    """The wing's cycle-mean mechanical (shaft) power [W] at each of
    ``times``: the model's cycle at the flight's true frequency, amplitude,
    airspeed and incidence there (``kinematics``: the rest, the configured
    twist and stroke); 0 while gliding. What a truth drive turns into a
    battery draw."""
    import dataclasses

    out = []
    for t in times:
        i = min(int(np.searchsorted(flight.time, t)), flight.time.size - 1)
        if flight.gliding[i]:
            out.append(0.0)
            continue
        point = dataclasses.replace(
            kinematics, frequency_hz=float(flight.frequency_hz[i]),
            airspeed=float(flight.airspeed[i]), flap_amplitude=float(flight.amplitude[i]),
            axis_incidence=float(flight.axis_incidence[i]))
        out.append(model.cycle(point, n_time_steps).power_mech)
    return np.array(out)


def specific_force(flight: SyntheticFlight, model, twist_gradient: float, twist_phase: float,
                   mass_kg: float, lift_factor: float = 1.0, drag_area_m2: float = 0.0,
                   every: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What an accelerometer at the centre of gravity of a truth aircraft
    reads at every ``every``-th sample: its aerodynamic force over its mass,
    in body axes (REP 103: x forward, z up) [m/s^2]. The truth aircraft is the
    model's with ``lift_factor`` times its lift and a body of ``drag_area_m2``
    (drag along the air flow), flying the flight's true kinematics at the
    model's density; the stroke's frequency ramps are taken as steady.
    Returns (times, x, z)."""
    rows = range(0, flight.time.size, every)
    times, xs, zs = [], [], []
    for i in rows:
        speed, angle = float(flight.airspeed[i]), float(flight.axis_incidence[i])
        now = model.instant(_state_at(flight, i, twist_gradient, twist_phase))
        x, z = body_force(now.thrust, lift_factor * now.lift, angle)
        drag_x, drag_z = body_drag_force(0.5 * model.params.density * speed**2, drag_area_m2,
                                         angle)
        times.append(float(flight.time[i]))
        xs.append((x + drag_x) / mass_kg)
        zs.append((z + drag_z) / mass_kg)
    return np.array(times), np.array(xs), np.array(zs)
