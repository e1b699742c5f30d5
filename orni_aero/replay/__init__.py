# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Logs through the onboard estimator: the replay driver (``driver``), the
bag it records (``bag_recorder``), campaigns of many logs (``campaign``) and
what a log holds before a replay (``inspect``). The sources they read are
orni_aero.sources'."""
