"""Subscriptions served on a thread of their own, off rclpy's executor.

rclpy's executor rebuilds its wait set from every entity of the node (our
subscriptions and timers, and six parameter services) on each wake-up, a
large share of a core at 500 flap samples a second before any work is done
(docs/benchmarks.md). The sensor inputs get a minimal loop instead: one wait
set, for their subscriptions and a guard condition, that takes one message of
each ready subscription per wake-up. The wait set is level-triggered, so a
subscription with more messages waiting is ready again at once; draining each
instead would pay an empty take at every sample to find the end.

The subscriptions belong to a second node that no executor spins (otherwise
the executor would take their messages too); it has no parameter services.
"""

from __future__ import annotations

import threading

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node


class InputThread:
    """Calls each ``callback(msg)`` for the messages of its topic, in order of
    arrival per topic, on one thread of its own.

    ``inputs`` holds (message type, topic, callback) or (message type, topic,
    callback, raw): with raw true the callback gets the serialized message
    (bytes), as with rclpy's ``create_subscription(..., raw=True)``."""

    def __init__(self, owner: Node, inputs: list[tuple], qos, name: str = "inputs"):
        self._owner = owner
        self.errors = 0  # callbacks that raised (logged, at most every 5 s)
        self._node = Node(f"{owner.get_name()}_{name}", namespace=owner.get_namespace(),
                          context=owner.context, start_parameter_services=False,
                          enable_rosout=False)
        self._inputs = []
        for msg_type, topic, callback, *raw in inputs:
            subscription = self._node.create_subscription(msg_type, topic, lambda m: None, qos,
                                                          raw=bool(raw and raw[0]))
            self._inputs.append((subscription, msg_type, callback))
        self._guard = self._node.create_guard_condition(lambda: None)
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
                while self._running and context.ok():
                    wait_set.clear_entities()
                    for handle, *_ in handles:
                        wait_set.add_subscription(handle)
                    wait_set.add_guard_condition(guard)
                    wait_set.wait(200_000_000)  # 0.2 s, so that shutdown is seen
                    ready = wait_set.get_ready_entities("subscription")
                    for handle, msg_type, callback, raw in handles:
                        if handle.pointer in ready:  # an empty take costs too
                            self._take(handle, msg_type, callback, raw)
            finally:
                for handle, *_ in handles:
                    handle.__exit__(None, None, None)

    def _take(self, handle, msg_type, callback, raw: bool) -> None:
        taken = handle.take_message(msg_type, raw)
        if taken is None:
            return
        try:
            callback(taken[0])
        except Exception as exc:  # a bad message must not end the inputs
            self.errors += 1
            self._owner.get_logger().error(f"{self._thread.name}: {exc!r} ({self.errors} "
                                           "so far)", throttle_duration_sec=5.0)

    def stop(self) -> None:
        self._running = False
        self._guard.trigger()
        self._thread.join(2.0)
        self._node.destroy_node()
