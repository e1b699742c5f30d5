# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The start and end every node shares (as in ros2/examples): init, spin,
and a clean exit on Ctrl-C or an external shutdown, never a traceback; a bad
parameter or source ends the process with status 2 and the reason."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from orni_aero.errors import InputError


def run_node(name: str, make_node: Callable, spin: Callable, args=None) -> int:
    """Create the node, ``spin(node)``, then ``node.close()`` (if it has one),
    destroy it and shut rclpy down.

    On Ctrl-C (or SIGTERM) rclpy's signal handler shuts the context down
    from the signal, wherever the node is: a parameter being declared, a
    publisher or the executor's wait set being made then fail with an
    RCLError ("the given context is not valid"). That is the shutdown asked
    for, and ends the node as Ctrl-C does (status 0); an RCLError while the
    context is still valid is a real one, and raised."""
    # Until rclpy's handler is in, Ctrl-C is a KeyboardInterrupt (also where
    # SIGINT came ignored, as in a shell's background job).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    node = None
    try:
        try:
            rclpy.init(args=args)
        except RuntimeError as exc:  # RCLError: the ROS arguments do not parse
            print(f"{name}: cannot start: its ROS arguments: {_rcl_reason(exc)}",
                  file=sys.stderr)
            return 2
        node = make_node()
        spin(node)
    except InputError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # rclpy's RCLError is one
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def _rcl_reason(exc: BaseException) -> str:
    """rcl's message without its source locations (", at /project/src/...")."""
    text = str(exc).removeprefix("failed to initialize rcl: ")
    return text.split(", at /")[0]
