# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Being on a live MAVLink link: its transport and framing, MAVLink 2
signing, the autopilot's streams, commands and acknowledgements, forwarding
to a ground station, the node as a component of the vehicle (its answers and
parameters) and the downlink. Imported where a live link is opened, never
by a log's replay (docs/architecture.md)."""
