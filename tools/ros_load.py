# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The harshest load the ROS tests are asked to hold (issue 37, item 8): busy
loops, one per core asked for, and rclpy flooders that publish 1 KB strings
and JointState on unrelated topics at 500 Hz each, on the very domains the
tests are on (found as they start: every process of the colcon install's
executables, by its ROS_DOMAIN_ID).

    python tools/ros_load.py --busy 2 --flooders 2 -- python -m pytest -m ros

runs the command under that load and exits with its status."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

FLOOD_HZ = 500.0


def busy() -> None:
    while True:
        pass


def test_domains() -> set[int]:
    """The ROS_DOMAIN_ID of every running installed orni_aero executable."""
    domains = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if b"lib/orni_aero/" not in (proc / "cmdline").read_bytes():
                continue
            environ = (proc / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        for item in environ:
            if item.startswith(b"ROS_DOMAIN_ID="):
                domains.add(int(item.split(b"=", 1)[1]))
    return domains


def flood() -> None:
    """Publish on every domain a test is on, at FLOOD_HZ a topic each."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    floods: dict[int, tuple] = {}
    text = String(data="x" * 1024)
    joints = JointState(name=[f"joint_{i}" for i in range(8)], position=[0.1] * 8)
    next_scan = 0.0
    period = 1.0 / FLOOD_HZ
    while True:
        now = time.monotonic()
        if now >= next_scan:
            next_scan = now + 0.5
            wanted = test_domains()
            for domain in set(floods) - wanted:
                context, node, _, _ = floods.pop(domain)
                node.destroy_node()
                rclpy.shutdown(context=context)
            for domain in wanted - set(floods):
                context = rclpy.Context()
                rclpy.init(context=context, domain_id=domain)
                node = rclpy.create_node(f"flooder_{os.getpid()}", context=context)
                floods[domain] = (context, node, node.create_publisher(String, "load/text", 10),
                                  node.create_publisher(JointState, "load/joints", 10))
        for _, _, text_pub, joint_pub in floods.values():
            text_pub.publish(text)
            joint_pub.publish(joints)
        time.sleep(max(0.0, period - (time.monotonic() - now)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--busy", type=int, default=2)
    parser.add_argument("--flooders", type=int, default=2)
    parser.add_argument("--role", choices=("busy", "flood"), help=argparse.SUPPRESS)
    parser.add_argument("command", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    if args.role == "busy":
        busy()
    if args.role == "flood":
        flood()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    load = [subprocess.Popen([sys.executable, __file__, "--role", "busy"])
            for _ in range(args.busy)]
    load += [subprocess.Popen([sys.executable, __file__, "--role", "flood"])
             for _ in range(args.flooders)]
    try:
        return subprocess.call(command)
    finally:
        for process in load:
            process.kill()
            process.wait()


if __name__ == "__main__":
    sys.exit(main())
