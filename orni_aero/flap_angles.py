# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A configuration's flap source as flap angles: the raw values its kind
carries (``flap_sources.py``: a servo's PWM, a crank's rpm, an angle) to
flap angles and back, with the calibration of ``mavlink.*``. Apart from
aircraft.py so that a source (and mavlink_bridge, which never estimates)
loads no model."""

from __future__ import annotations

import math

from orni_aero.config import Config
from orni_aero.flap_sources import Crank, FlapSourceKind, PwmCalibration


def servo_calibration(cfg: Config) -> PwmCalibration:
    """mavlink.servo_*: the servo's PWM to flap angle line [us -> rad]."""
    mav = cfg.mavlink
    return PwmCalibration.through(
        (mav.servo_pwm_min_us, mav.servo_pwm_max_us),
        (math.radians(mav.servo_angle_min_deg), math.radians(mav.servo_angle_max_deg)))


def crank(cfg: Config) -> Crank:
    """mavlink.gear_ratio and crank_*: a crank of its own (it integrates)."""
    mav = cfg.mavlink
    return Crank(mav.gear_ratio, math.radians(mav.crank_amplitude_deg),
                 math.radians(mav.crank_mean_deg))


def flap_decoder(cfg: Config, kind: FlapSourceKind):
    """(time [s], raw value) -> flap angle [rad] or None, for a source of
    this kind: each call makes a new one (a crank integrates its phase)."""
    if kind.unit == "pwm_us":
        calibration = servo_calibration(cfg)
        return lambda t, pwm: calibration.angle(pwm)
    if kind.unit == "rpm":
        return crank(cfg).angle
    return lambda t, angle: angle


def flap_encoder(cfg: Config, kind: FlapSourceKind):
    """(flap angle [rad], flap frequency [Hz]) -> the raw value a source of
    this kind would carry (synthetic logs)."""
    if kind.unit == "pwm_us":
        calibration = servo_calibration(cfg)
        return lambda angle, frequency: calibration.pwm(angle)
    if kind.unit == "rpm":
        motor = crank(cfg)
        return lambda angle, frequency: motor.rpm(frequency)
    return lambda angle, frequency: angle
