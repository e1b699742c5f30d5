# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Where the estimator's inputs come from: one module per format, and what
they share.

* ``common``: counts, errors, the trust a log's time gets, pacing, status;
* ``mavlink``: MAVLink links and logs (.tlog, DataFlash .bin/.log) over
  pymavlink, messages to events, a live link's (on orni_aero.link, which
  it imports only then) and a log's alike; ``autopilot_clock`` reads the
  autopilot's time of a message;
* ``ulog``: PX4 logs; ``bag``: rosbag2 bags (MCAP through ``mcap_reader``,
  written by ``mcap_writer``; sqlite3 through rosbags);
* ``opening``: ``open_source``, the one a URL or path names.

What drives the estimator with them is orni_aero.replay. (Until 0.9 this was
``orni_aero.mavlink``; nothing outside the package imported it, so no alias
is kept.)"""
