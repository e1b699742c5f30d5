# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The inputs table (orni_aero/onboard/inputs.py) reaches the live link
(issue 37, item 4): each MAVLink carrier names its stream group and its
autopilot-time field, and the link's stream requests and the autopilot
clock's time lookup are made from them, not from lists of their own."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from orni_aero.link.autopilot import DATA_STREAM_OF
from orni_aero.onboard import inputs
from orni_aero.onboard.inputs import INPUTS, Carrier, mavlink_messages
from orni_aero.sources.autopilot_clock import AUTOPILOT_TIME, autopilot_time


@pytest.mark.parametrize("record", INPUTS, ids=lambda i: i.kind)
def test_every_mavlink_carrier_is_asked_for_and_timed_as_its_record_says(record):
    for carrier in record.mavlink:
        message = carrier.message
        assert carrier.stream is not None, message  # the autopilot can be asked for it
        assert DATA_STREAM_OF[message] == carrier.stream
        assert hasattr(mavlink2, f"MAVLINK_MSG_ID_{message}")  # SET_MESSAGE_INTERVAL's id
        fields = getattr(mavlink2, f"MAVLink_{message.lower()}_message").fieldnames
        if carrier.autopilot_time is None:
            assert message not in AUTOPILOT_TIME
            assert not {"time_boot_ms", "time_usec"} & set(fields), message
        else:
            assert AUTOPILOT_TIME[message] == carrier.autopilot_time
            assert carrier.autopilot_time[0] in fields


def test_the_schema_lets_every_mavlink_carrier_be_asked_for():
    """mavlink.stream_rates takes exactly the table's MAVLink carriers (and
    "flap"): the schema, a layer below the table, keeps its own list."""
    from orni_aero.config.schema import STREAM_MESSAGES

    assert set(STREAM_MESSAGES) == {"flap", *mavlink_messages()}


def test_the_time_a_message_is_read_at_is_the_field_its_carrier_names():
    """Real pymavlink messages: the autopilot time read is the named field's."""
    mav = mavlink2.MAVLink(None)
    attitude = mav.attitude_encode(12345, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0)
    highres = mav.highres_imu_encode(7_000_000, *([0.0] * 13), 0)
    vfr = mav.vfr_hud_encode(7.0, 7.0, 0, 50, 100.0, 0.5)
    assert autopilot_time(attitude, "ATTITUDE", None) == pytest.approx(12.345)
    assert autopilot_time(highres, "HIGHRES_IMU", None) == pytest.approx(7.0)
    assert autopilot_time(vfr, "VFR_HUD", None) is None  # VFR_HUD has no time: on receipt


def test_two_carriers_of_one_message_that_disagree_are_refused(monkeypatch):
    """SCALED_PRESSURE carries two inputs: a record that gave it another
    stream group would ask the autopilot twice, differently."""
    pressure, temperature = (i for i in INPUTS if i.mavlink and
                             i.mavlink[0].message == "SCALED_PRESSURE")
    wrong = Carrier("SCALED_PRESSURE", lambda m: 0.01 * m.temperature,
                    stream=inputs.MAV_DATA_STREAM_EXTRA1, autopilot_time=inputs.BOOT_MS)
    changed = tuple(i if i is not temperature else
                    type(i)(**{**i.__dict__, "mavlink": (wrong,)}) for i in INPUTS)
    monkeypatch.setattr(inputs, "INPUTS", changed)
    with pytest.raises(ValueError, match="SCALED_PRESSURE: its carriers name two streams"):
        mavlink_messages()


#: A value of each kind the synthetic log writes (its units: the table's).
WRITTEN = {"airspeed": 9.5, "climb": 1.25, "attitude": (0.0, 0.1, 0.0),
           "accel": (0.5, 0.0, 9.0), "pressure": 80000.0, "temperature": 35.0,
           "battery": (12.0, 5.0)}


@pytest.mark.parametrize("kind", sorted(WRITTEN))
def test_the_synthetic_log_writes_each_input_by_its_carrier_of_the_table(kind):
    """make-log's messages come from the table: each input's written carrier
    (its first MAVLink carrier with fields) round-trips a value through real
    pymavlink bytes, its time field holding the autopilot time."""
    from orni_aero.onboard.inputs import mavlink_message, written_carrier

    carrier = written_carrier(kind)
    msg = mavlink_message(mavlink2, carrier.message, 12.345, {kind: WRITTEN[kind]})
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    decoded = mav.decode(bytearray(msg.pack(mav)))
    assert decoded.get_type() == carrier.message
    assert carrier.value(decoded) == pytest.approx(WRITTEN[kind], rel=1e-3, abs=2e-3)
    if carrier.autopilot_time is not None:
        assert autopilot_time(decoded, carrier.message, None) == pytest.approx(12.345,
                                                                              abs=1e-3)
    # Every kind of the table but the flap (the flap source's) and the
    # sideslip (no vane in a synthetic flight) is written.
    assert set(WRITTEN) == {i.kind for i in INPUTS if i.mavlink} - {"sideslip"}
