# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The entry points of the ROS executables (``ros2 run orni_aero NAME``).

They import nothing until Ctrl-C is a KeyboardInterrupt, and import their
node (rclpy, numpy, scipy: about a second) inside, so that Ctrl-C or SIGTERM
at any moment of a start ends the process cleanly, status 0: during the
imports here, later in :func:`orni_aero.nodes.run.run_node`. A SIGINT that
came ignored (a shell's background job) is taken back to Python's default:
else a Ctrl-C during the imports would be lost, and the node run on."""

from __future__ import annotations

import signal


def _interruptible() -> None:
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)


def aero_node() -> int:
    _interruptible()
    try:
        from orni_aero.nodes.aero_node import main
    except KeyboardInterrupt:
        return 0
    return main()


def mavlink_bridge() -> int:
    _interruptible()
    try:
        from orni_aero.nodes.mavlink_bridge import main
    except KeyboardInterrupt:
        return 0
    return main()


def optimizer_node() -> int:
    _interruptible()
    try:
        from orni_aero.nodes.optimizer_node import main
    except KeyboardInterrupt:
        return 0
    return main()
