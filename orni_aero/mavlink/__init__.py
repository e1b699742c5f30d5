# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The sources and links: MAVLink links and logs (.tlog, DataFlash .bin)
over pymavlink, PX4 logs (ULog), rosbag2 bags (MCAP, sqlite3), and the
autopilot link. What drives the estimator with them is orni_aero.replay."""
