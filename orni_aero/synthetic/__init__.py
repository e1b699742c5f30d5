# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Synthetic flights: the truth a flight would be (``flight``) and the
MAVLink telemetry log it would leave (``tlog``), for the demo, the tests and
the benchmarks."""
