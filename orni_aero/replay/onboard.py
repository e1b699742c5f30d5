# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The flight log closes the loop: the estimates aero_node sent during the
flight (its NAMED_VALUE_FLOATs in a ground station's .tlog, ArduPilot's
NVAL records in its DataFlash log) against the replay's own.

aero_node names each value's estimate by the autopilot time of the flap
sample it is of (time_boot_ms), so each onboard value is compared with the
replay's value at the very flap sample, not at a nearby time. The two agree
as far as the two runs saw the same inputs at the same times: the node
stamps a live sample with the autopilot time mapped to its clock, the
replay with the log's time (about a part in a thousand of difference, the
logging's jitter), or with ``mavlink.log_time_stamps: autopilot`` as the node
did (the same to a NAMED_VALUE_FLOAT's float32)."""

from __future__ import annotations

import statistics
from collections import OrderedDict

from orni_aero.onboard.estimator import Estimate
from orni_aero.onboard.outputs import TELEMETRY_NAMES, telemetry_values
from orni_aero.report import cell

#: The columns of ``replay --onboard-csv``: a row per onboard value.
ONBOARD_COLUMNS = ("time_boot_ms", "name", "onboard", "replay", "difference")
#: The replay's estimates kept by their flap sample's autopilot time: an
#: onboard value comes within a second of its sample (at 2 Hz telemetry).
RECENT_ESTIMATES = 4096


class OnboardComparison:
    """Fed after each flap sample of a replay (``after_flap``), it takes
    the source's onboard values read so far and compares each with the
    replay's value of the same name at the same flap sample."""

    def __init__(self, source):
        self._source = source
        self._recent: OrderedDict[int, dict[str, float]] = OrderedDict()
        #: (time_boot_ms, name, onboard, replayed or None), in the log's
        #: order: the summary's and the rows of ``replay --onboard-csv``.
        self.pairs: list[tuple[int, str, float, float | None]] = []

    @staticmethod
    def applies(source) -> bool:
        return source.onboard_values is not None

    def after_flap(self, result) -> None:
        source = self._source
        boot_ms = source.flap_boot_ms
        if boot_ms is not None and isinstance(result, Estimate):
            recent = self._recent
            # The estimate itself (each is a new object): its telemetry values
            # are made only where a logged value of the node's meets it, not for
            # every sample of a log that holds none (issue 38, item 7).
            recent[boot_ms] = result
            if len(recent) > RECENT_ESTIMATES:
                recent.popitem(last=False)
        self.take()

    def take(self) -> None:
        values, recent = self._source.onboard_values, self._recent
        while values:
            boot_ms, name, onboard = values.popleft()
            estimate = recent.get(boot_ms)
            replayed = None if estimate is None else dict(telemetry_values(estimate)).get(name)
            self.pairs.append((boot_ms, name, onboard, replayed))

    def rows(self):
        """The CSV's rows: each onboard value beside the replay's at its flap
        sample (empty where the replay had none there)."""
        self.take()
        for boot_ms, name, onboard, replayed in self.pairs:
            yield [boot_ms, name, cell(onboard, 7),
                   "" if replayed is None else cell(replayed, 7),
                   "" if replayed is None else cell(onboard - replayed, 7)]

    def summary(self) -> dict:
        """Per name: values compared, and unmatched (no replay estimate at
        their flap sample); the median and largest absolute difference
        (onboard - replay, in the value's unit) and relative difference."""
        self.take()
        out = {}
        for name in TELEMETRY_NAMES:
            mine = [(onboard, replayed) for _, n, onboard, replayed in self.pairs if n == name]
            if not mine:
                continue
            absolute = [abs(o - r) for o, r in mine if r is not None]
            relative = [abs(o - r) / max(abs(r), 1e-12) for o, r in mine if r is not None]
            found = bool(absolute)
            out[name] = {
                "compared": len(absolute), "unmatched": len(mine) - len(absolute),
                "median_difference": statistics.median(absolute) if found else None,
                "largest_difference": max(absolute) if found else None,
                "median_relative": statistics.median(relative) if found else None,
                "largest_relative": max(relative) if found else None}
        return out
