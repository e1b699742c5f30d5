# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""What many tests do, in one place and without ROS (the ROS helpers are in
helpers.py): run the command line as a user does, and feed a synthetic
flight to an estimator sample by sample."""

from __future__ import annotations

import subprocess
import sys

import numpy as np


def run_cli(*args, timeout: float = 300):
    """``orni-aero ARGS`` as its own process (``python -m orni_aero``): the
    CompletedProcess, with its text output."""
    return subprocess.run([sys.executable, "-m", "orni_aero", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def _at(values, i: int):
    """An input's value at sample i: a per-sample array or a constant."""
    return float(values[i]) if isinstance(values, np.ndarray) else values


def feed_flight(estimator, flight, *, angles=None, airspeed=None, pitch=None, climb=None,
                accel=None) -> list:
    """Give a synthetic flight to ``estimator``: at each flap sample's time,
    first the airspeed (the flight's own, or a constant), the attitude pitch
    (an array, a constant, or None: no imu), the climb rate (an array or
    None) and the accelerometer where ``accel`` ({time: (x, z)}) has a value;
    then the flap angle (the flight's, or ``angles``). Returns what each flap
    sample gave (Estimate or Refusal)."""
    airspeed = flight.airspeed if airspeed is None else airspeed
    angles = flight.flap_angle if angles is None else angles
    out = []
    for i, t in enumerate(flight.time):
        estimator.airspeed_sample(t, _at(airspeed, i))
        if pitch is not None:
            estimator.pitch_sample(t, _at(pitch, i))
        if climb is not None:
            estimator.velocity_sample(t, _at(climb, i))
        if accel is not None and float(t) in accel:
            x, z = accel[float(t)]
            estimator.accel_sample(t, x, 0.0, z)
        out.append(estimator.flap_sample(t, angles[i]))
    return out
