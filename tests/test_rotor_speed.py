"""Rotor speed rows (gcs_estimator/logs/rotor_speed.py) and listen's decoding of RAW_RPM / ESC_TELEMETRY_1_TO_4
(gcs_estimator/link/listen_topics.py): one row per ESC sample at the time it was first heard; a motor lost makes
a gap, not a stale value; the stream requests ask for the rotor speed only for an rpm airframe."""
from __future__ import annotations

import pytest

from gcs_estimator.link.listen_topics import TopicDecoder
from gcs_estimator.link.listener import Item, M, apm
from gcs_estimator.link.stream_requests import ESC_TELEMETRY_ID, msg_name, wanted_streams
from gcs_estimator.logs.rotor_speed import RotorRows


def test_per_motor_messages_make_one_row_at_the_first_messages_time():
    r = RotorRows(4)
    assert [r.one(1.0, i, 100.0 + i) for i in (3, 0, 1)] == [None, None, None]   # the simulator's order
    assert r.one(1.004, 2, 102.0) == (100.0, 101.0, 102.0, 103.0)
    assert r.t == [1.0]
    for i in range(4):                                    # the same sample again (a faster stream): dropped
        r.one(1.1, i, 100.0 + i)
    assert len(r.rows) == 1 and r.repeats == 1
    r.one(1.2, 0, 1.0)
    r.one(1.2, 1, 1.0)
    r.one(1.24, 0, 2.0)                                   # motor 2 and 3 lost: the partial row is dropped
    for i in (1, 2, 3):
        r.one(1.24, i, 2.0)
    assert r.rows[-1] == (2.0, 2.0, 2.0, 2.0) and r.t[-1] == 1.24 and len(r.rows) == 2
    assert r.one(1.3, 7, 5.0) is None                     # a motor the airframe does not have


def test_whole_messages_and_dedupe_off():
    r = RotorRows(4, dedupe=False)
    assert r.whole(0.0, [1, 2, 3, 4, 0, 0]) == (1.0, 2.0, 3.0, 4.0)
    assert r.whole(0.1, [1, 2, 3, 4]) == (1.0, 2.0, 3.0, 4.0)
    assert RotorRows(6).whole(0.0, [1, 2, 3, 4]) is None      # ESC_TELEMETRY_1_TO_4 has 4 motors
    assert r.series().values.shape == (2, 4)


def _item(msg_id, values, t_rx=0.0):
    return Item(1, 1, msg_id, values, None, t_rx)


def test_decoder_stamps_rotor_speed_when_heard_and_prefers_raw_rpm():
    got = []
    d = TopicDecoder(lambda *a: got.append(a), "pwm", 4, rotor=True)
    d.on_item(_item(M.MAVLINK_MSG_ID_RAW_RPM, (0, 5000.0)))           # before any stamp: nothing to put it at
    d.on_item(_item(M.MAVLINK_MSG_ID_HIGHRES_IMU, (2_000_000, 0, 0, 0, 0, 0, -9.8, 0b111111)))
    for i in (3, 0, 1, 2):
        d.on_item(_item(M.MAVLINK_MSG_ID_RAW_RPM, (i, 5000.0 + i)))
    rot = [g for g in got if g[0] == "rotor"]
    assert rot == [("rotor", pytest.approx(2.0), (5000.0, 5001.0, 5002.0, 5003.0))]
    d.on_item(_item(apm.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4, (1, 2, 3, 4)))   # RAW_RPM heard: ignored
    assert len([g for g in got if g[0] == "rotor"]) == 1 and d.rotor_source == "RAW_RPM"
    e = TopicDecoder(lambda *a: got.append(a), "pwm", 4, rotor=True)
    e.on_item(_item(M.MAVLINK_MSG_ID_ATTITUDE, (3000, 0.0, 0.0, 0.0)))
    e.on_item(_item(apm.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4, (11000, 11100, 11200, 11300)))
    assert got[-1] == ("rotor", pytest.approx(3.0), (11000.0, 11100.0, 11200.0, 11300.0))
    n = len(got)
    TopicDecoder(lambda *a: got.append(a), "pwm", 4).on_item(_item(M.MAVLINK_MSG_ID_RAW_RPM, (0, 1.0)))
    assert len(got) == n                                                 # a curve airframe: not decoded


def test_rotor_stream_asked_for_only_with_the_rpm_model():
    px4, ap = M.MAV_AUTOPILOT_PX4, M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert M.MAVLINK_MSG_ID_RAW_RPM not in wanted_streams(px4, "pwm", 250.0)
    assert wanted_streams(px4, "pwm", 250.0, rotor=True)[M.MAVLINK_MSG_ID_RAW_RPM] == 250.0
    w = wanted_streams(ap, "pwm", 400.0, rotor=True)
    assert w[ESC_TELEMETRY_ID] == 400.0 and M.MAVLINK_MSG_ID_RAW_RPM not in w
    assert msg_name(ESC_TELEMETRY_ID) == "ESC_TELEMETRY_1_TO_4"
