"""MAVLink in and out: sources (live links, .tlog, DataFlash .bin), replay
through the onboard estimator, and synthetic flight logs."""
