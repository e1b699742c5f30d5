# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Subscriptions of a node served on a thread of their own, off rclpy's
executor.

rclpy's executor rebuilds its wait set from every entity of the node (our
subscriptions and timers, and six parameter services) on each wake-up, a
large share of a core at 500 flap samples a second before any work is done
(docs/benchmarks.md). The sensor inputs get a minimal loop instead: one wait
set, for their subscriptions and a guard condition, that takes one message of
each ready subscription per wake-up. The wait set is level-triggered, so a
subscription with more messages waiting is ready again at once; draining each
instead would pay an empty take at every sample to find the end.

The subscriptions are the node's own (``ros2 node info`` lists them, a remap
by node name and ``qos_overrides.<topic>.subscription.*`` parameters apply
to them), in a callback group that the executor never runs
(:class:`ServedElsewhere`): the executor filters every entity through its
group's ``can_execute`` before it waits, so it never waits on them nor
takes their messages; this thread does.

Why not ``rclpy.experimental.EventsExecutor``, which also avoids the
rebuild: a review measured it at 0.08-0.10 CPU-s/s against this thread's
0.08 at 600 messages a second, so it is no cheaper, and it saw nothing
delivered when the executor spun on a background thread, which is how
aero_node would have to run it beside its timers. The wait set here is
rclpy's own (``_rclpy.WaitSet``, what its executors wait on), private
because Jazzy's rclpy has no public wrapper of it: its use is this one
module, and the ROS tests run it (``inputs.input_thread`` defaults to true).
"""

from __future__ import annotations

import threading
import time

from rclpy.callback_groups import CallbackGroup
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions


class ServedElsewhere(CallbackGroup):
    """A callback group whose entities no executor runs: a thread of their
    own waits on them and calls their callbacks."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class InputThread:
    """Calls each ``callback(msg)`` for the messages of its topic, in order of
    arrival per topic, on one thread of its own.

    ``inputs`` holds (message type, topic, callback) or (message type, topic,
    callback, raw): with raw true the callback gets the serialized message
    (bytes), as with rclpy's ``create_subscription(..., raw=True)``. The
    subscriptions are created on ``owner`` with its QoS overriding options."""

    def __init__(self, owner: Node, inputs: list[tuple], qos, name: str = "inputs",
                 min_interval_s: float = 0.0):
        self._owner = owner
        #: The shortest time between two wake-ups [s]: the messages that came
        #: meanwhile are all taken at the next one (0: a wake-up per message).
        self._min_interval_s = min_interval_s
        self.errors = 0  # callbacks that raised (logged, at most every 5 s)
        group = ServedElsewhere()
        self._inputs = []
        for msg_type, topic, callback, *raw in inputs:
            subscription = owner.create_subscription(
                msg_type, topic, callback, qos, callback_group=group,
                raw=bool(raw and raw[0]),
                qos_overriding_options=QoSOverridingOptions.with_default_policies())
            self._inputs.append((subscription, msg_type, callback))
        self._guard = owner.create_guard_condition(lambda: None, callback_group=group)
        self._running = True
        self._thread = threading.Thread(target=self._run, name=f"{name} thread", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        context = self._owner.context
        handles = [(sub.handle, msg_type, callback, sub.raw)
                   for sub, msg_type, callback in self._inputs]
        guard = self._guard.handle
        with guard, context.handle:
            for handle, *_ in handles:
                handle.__enter__()
            try:
                wait_set = _rclpy.WaitSet(len(handles), 1, 0, 0, 0, 0, context.handle)
                interval, woken = self._min_interval_s, -1.0
                while self._running and context.ok():
                    wait_set.clear_entities()
                    for handle, *_ in handles:
                        wait_set.add_subscription(handle)
                    wait_set.add_guard_condition(guard)
                    wait_set.wait(200_000_000)  # 0.2 s, so that shutdown is seen
                    ready = wait_set.get_ready_entities("subscription")
                    if interval:
                        # Let the messages of the rest of the interval gather,
                        # then take them all: one wait for several.
                        now = time.monotonic()
                        if now - woken < interval:
                            time.sleep(interval - (now - woken))
                        woken = time.monotonic()
                    for handle, msg_type, callback, raw in handles:
                        if handle.pointer in ready:  # an empty take costs too
                            while self._take(handle, msg_type, callback, raw) and interval:
                                pass
            finally:
                for handle, *_ in handles:
                    handle.__exit__(None, None, None)

    def _take(self, handle, msg_type, callback, raw: bool) -> bool:
        """Take one message and call its callback; False where there was none."""
        taken = handle.take_message(msg_type, raw)
        if taken is None:
            return False
        try:
            callback(taken[0])
        except Exception as exc:  # a bad message must not end the inputs
            self.errors += 1
            self._owner.get_logger().error(f"{self._thread.name}: {exc!r} ({self.errors} "
                                           "so far)", throttle_duration_sec=5.0)
        return True

    def stop(self) -> None:
        self._running = False
        self._guard.trigger()
        self._thread.join(2.0)
