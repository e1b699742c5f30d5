# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""One way to open what a user names, for the replay and the nodes alike:
:func:`open_source` gives the source of a log, a bag or (for the nodes) a
live link, each satisfying orni_aero.onboard.events.Source."""

from __future__ import annotations

import os
import stat

from orni_aero.config import Config
from orni_aero.sources.bag import BagSource, is_bag
from orni_aero.sources.common import SourceError
from orni_aero.sources.mavlink import MavlinkSource
from orni_aero.sources.mavlink_logs import is_log
from orni_aero.sources.ulog import UlogSource, is_ulog

#: The forms of a live link pymavlink takes.
LIVE_PREFIXES = ("udp:", "udpin:", "udpout:", "udpbcast:", "tcp:", "tcpin:", "serial:",
                 "/dev/", "com")


def is_device(path: str) -> bool:
    """A path that is no file: a character device (a serial port, a
    terminal), a FIFO or a socket: read, it never ends."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)


def open_source(path: str, cfg: Config, flap_source: str | None = None,
                topics: dict[str, str] | None = None, open_live=None):
    """The source of a log or bag (MavlinkSource, UlogSource, BagSource), by
    what the file is; given ``open_live`` (link.live.open_live: the nodes'
    mavlink.url), a live MAVLink link too, opened by it. Without, a live link
    is refused: a replay reads logs (a link never ends, and the replay would
    talk to the vehicle)."""
    live = open_live is not None
    if not live and is_device(path):
        raise SourceError(f"{path}: a device (a serial port: a live link), not a log; replay "
                          "reads logs (.tlog, .bin, .ulg, a rosbag2 bag); for a live link run "
                          "aero_node or mavlink_bridge with mavlink.url")
    if is_bag(path):
        return BagSource(path, cfg, topics)
    if topics:
        raise SourceError("--topic: only for a rosbag2 bag")
    if is_ulog(path):
        return UlogSource(path, cfg, flap_source)
    if is_log(path) or os.path.exists(path):  # another file type is refused there
        return MavlinkSource(path, cfg, flap_source)
    if live:
        return open_live(path, cfg, flap_source)
    if path.lower().startswith(LIVE_PREFIXES):
        raise SourceError(f"{path}: a live link, not a log; replay reads logs (.tlog, .bin, "
                          ".ulg, a rosbag2 bag); for a live link run aero_node or "
                          "mavlink_bridge with mavlink.url")
    raise SourceError(f"{path}: no such log file (replay reads .tlog, .bin, .log, .ulg and "
                      "rosbag2 bags)")
