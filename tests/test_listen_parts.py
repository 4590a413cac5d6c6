"""The parts of ``gcs-estimator listen`` without processes: the live identifier against the batch pipeline, the
message → topic decoding (units, clocks), the stream requests (answers, fallbacks), sequence-gap losses.

Tolerances: the live identifier folds the same rows into the same normal equations as identify(), chunk by
chunk with the filter states carried, so the figures agree to rounding (1e-9 relative; measured: equal) when
its grid starts where the log does (here: the grid is fixed after the first ``calib_samples`` samples).
"""
from __future__ import annotations

import numpy as np
import pytest

from gcs_estimator.identification.live import LANDED_IN_AIR, LiveIdentifier, LiveOptions
from gcs_estimator.identification.pipeline import identify
from gcs_estimator.link.listen_topics import TopicDecoder
from gcs_estimator.link.listener import Item, M, System
from gcs_estimator.link.stream_requests import StreamRequests, wanted_streams
from simlab.synthetic_flight import Vehicle, simulate

V = Vehicle()


@pytest.fixture(scope="module")
def flight():
    return simulate(3, duration_s=42.0)


def _feed(li: LiveIdentifier, data, every_s: float = 0.3) -> None:
    """The flight's samples in time order, outputs stamped with the IMU, a process() every ``every_s``."""
    li.add("landed", float(data.t_s[0]) - 1.0, (float(LANDED_IN_AIR),))
    last = data.t_s[0]
    for k in range(data.n):
        t = float(data.t_s[k])
        li.add("imu", t, np.concatenate([data.gyro_rad_s[k], data.accel_m_s2[k]]))
        li.add("outputs", t, data.outputs[k])
        if k == li.live.calib_samples - 1 or t - last >= every_s:
            li.process()
            last = t
    li.finish()


def test_live_identifier_equals_the_batch_pipeline(flight):
    af = V.airframe(max_thrust=True)
    batch = identify(flight, af)
    li = LiveIdentifier(af, live=LiveOptions(calib_samples=10))
    _feed(li, flight)
    live = li.result()
    assert live.diagnostics["rows_used"] == batch.diagnostics["rows_used"]
    for name in ("inertia_kg_m2", "damping_n_m_s_rad", "constant_torque_n_m", "mass_kg", "motor_time_constant_s"):
        b, v = getattr(batch, name), getattr(live, name)
        for eb, ev in zip(b if isinstance(b, tuple) else (b,), v if isinstance(v, tuple) else (v,)):
            assert ev.valid and eb.valid, (name, ev.reason)
            assert ev.value == pytest.approx(eb.value, rel=1e-9, abs=1e-15), name
            assert ev.std == pytest.approx(eb.std, rel=1e-6), name


def test_live_identifier_result_is_cheap_to_read_and_cached(flight):
    li = LiveIdentifier(V.airframe(max_thrust=True), live=LiveOptions(calib_samples=10))
    _feed(li, flight)
    assert li.result() is li.result()


def test_live_identifier_without_outputs_says_so(flight):
    li = LiveIdentifier(V.airframe(max_thrust=True), live=LiveOptions(calib_samples=10))
    for k in range(0, 2000):
        li.add("imu", float(flight.t_s[k]), np.concatenate([flight.gyro_rad_s[k], flight.accel_m_s2[k]]))
    li.finish()
    r = li.result()
    assert not r.inertia_kg_m2[0].valid and "no actuator outputs heard" in r.inertia_kg_m2[0].reason
    assert r.missing and "no actuator outputs heard" in r.missing[0]


def test_grid_restarts_when_the_imu_rate_changes_before_use():
    af = V.airframe(max_thrust=True)
    li = LiveIdentifier(af, live=LiveOptions(calib_samples=50))
    t = 0.0
    for _ in range(60):                # 50 Hz first (the vehicle's default stream) ...
        t += 0.02
        li.add("imu", t, np.zeros(6))
    li.process()
    assert li.dt == pytest.approx(0.02)
    for _ in range(200):               # ... then 250 Hz once the interval asked for applies
        t += 0.004
        li.add("imu", t, np.zeros(6))
    li.process()
    assert li.dt == pytest.approx(0.004)


# --- messages → topics ------------------------------------------------------------------------
def _item(msg_id, values=None, msg=None, t_rx=0.0):
    return Item(1, 1, msg_id, values, msg, t_rx)


def test_scaled_and_raw_imu_units_and_the_first_kind_heard_is_kept():
    got = []
    d = TopicDecoder(lambda *a: got.append(a), "pwm", 4)
    d.on_item(_item(M.MAVLINK_MSG_ID_RAW_IMU, (2_000_000, 100, -200, 300, 0, 0, -1000)))
    assert got[-1][0] == "imu" and got[-1][1] == pytest.approx(2.0)
    assert got[-1][2][:3] == pytest.approx((0.1, -0.2, 0.3))          # mrad/s → rad/s
    assert got[-1][2][5] == pytest.approx(-9.80665)                   # mG → m/s²
    n = len(got)
    d.on_item(_item(M.MAVLINK_MSG_ID_SCALED_IMU, (2001, 0, 0, 0, 0, 0, -1000)))   # better kind, early: taken
    assert d.imu_kind == "SCALED_IMU" and len(got) == n + 1
    for k in range(60):
        d.on_item(_item(M.MAVLINK_MSG_ID_SCALED_IMU, (2002 + k, 0, 0, 0, 0, 0, -1000)))
    d.on_item(_item(M.MAVLINK_MSG_ID_HIGHRES_IMU, (3_000_000, 0, 0, 0, 0, 0, -9.8, 0b111111)))
    assert d.imu_kind == "SCALED_IMU"                                 # too late to switch


def test_servo_output_raw_uint32_clock_is_unwrapped_and_port_1_ignored():
    got = []
    d = TopicDecoder(lambda *a: got.append(a), "pwm", 4)
    d.on_item(_item(M.MAVLINK_MSG_ID_HIGHRES_IMU, (4294.0e6, 0, 0, 0, 0, 0, -9.8, 0b111111)))
    servo = lambda t_us, port=0: (t_us, port, 1100, 1200, 1300, 1400, *([0] * 12))   # noqa: E731
    d.on_item(_item(M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, servo(4294_000_000)))
    d.on_item(_item(M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, servo(4294_000_000 + 3000, port=1)))
    d.on_item(_item(M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, servo((4294_000_000 + 5000) % 2 ** 32)))
    outs = [g for g in got if g[0] == "outputs"]
    assert len(outs) == 2
    assert outs[1][1] - outs[0][1] == pytest.approx(0.005)
    assert outs[0][2] == [1100.0, 1200.0, 1300.0, 1400.0]


def test_stampless_landed_state_takes_the_last_stamp():
    got = []
    d = TopicDecoder(lambda *a: got.append(a), "pwm", 4)
    d.on_item(_item(M.MAVLINK_MSG_ID_ATTITUDE, (12_345, 0.1, 0.2, 0.3)))
    d.on_item(_item(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, msg=M.MAVLink_extended_sys_state_message(0, 2)))
    assert got[-1] == ("landed", pytest.approx(12.345), (2.0,))


def test_wrong_output_kind_is_noted_not_used():
    got = []
    d = TopicDecoder(lambda *a: got.append(a), "pwm", 4)
    d.on_item(_item(M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, (1000, *([0.5] * 16))))
    assert d.outputs_other_seen and not got


# --- stream requests --------------------------------------------------------------------------------
class _Recorder:
    def __init__(self):
        self.sent, self.said = [], []


def _requests(autopilot, wanted):
    rec = _Recorder()
    mav = M.MAVLink(None, srcSystem=255, srcComponent=191)
    r = StreamRequests(mav, (1, 1), autopilot, wanted, rec.sent.append, rec.said.append, ack_timeout_s=1.0, tries=2)
    return r, rec


def test_requests_go_one_at_a_time_and_follow_the_answers():
    r, rec = _requests(M.MAV_AUTOPILOT_PX4, wanted_streams(M.MAV_AUTOPILOT_PX4, "pwm", 250.0))
    r.poll(0.0)
    r.poll(0.1)
    assert len(rec.sent) == 1 and rec.sent[0].param1 == M.MAVLINK_MSG_ID_HIGHRES_IMU
    assert rec.sent[0].param2 == pytest.approx(4000.0)
    r.on_ack(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_RESULT_UNSUPPORTED, 0.2)   # HIGHRES_IMU refused
    assert rec.sent[-1].param1 == M.MAVLINK_MSG_ID_SCALED_IMU                   # the next IMU kind at once
    r.on_ack(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_RESULT_ACCEPTED, 0.3)
    assert rec.sent[-1].param1 == M.MAVLINK_MSG_ID_SCALED_IMU                   # next one at the next poll
    t = 0.4
    while not r.finished:            # nothing answers the rest: each tried twice, 1 s apart
        r.poll(t)
        t += 0.5
    states = r.states()
    assert states["HIGHRES_IMU"] == "refused: MAV_RESULT_UNSUPPORTED" and states["SCALED_IMU"] == "accepted"
    assert states["SERVO_OUTPUT_RAW"] == "no answer"
    assert sum(1 for m in rec.sent if m.param1 == M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW) == 2
    assert not any(m.get_type() == "REQUEST_DATA_STREAM" for m in rec.sent)      # PX4: no fallback


def test_ardupilot_falls_back_to_request_data_stream():
    r, rec = _requests(M.MAV_AUTOPILOT_ARDUPILOTMEGA, wanted_streams(M.MAV_AUTOPILOT_ARDUPILOTMEGA, "pwm", 200.0))
    assert rec.sent == [] and r.queue[0].msg_id == M.MAVLINK_MSG_ID_RAW_IMU
    t = 0.0
    while not r.finished:
        r.poll(t)
        t += 1.1
    r.poll(t)
    streams = [m for m in rec.sent if m.get_type() == "REQUEST_DATA_STREAM"]
    groups = {m.req_stream_id: m.req_message_rate for m in streams}
    assert groups[M.MAV_DATA_STREAM_RAW_SENSORS] == 200 and groups[M.MAV_DATA_STREAM_RC_CHANNELS] == 200
    assert groups[M.MAV_DATA_STREAM_EXTRA1] == 50 and all(m.start_stop == 1 for m in streams)


def test_sequence_gaps_count_lost_messages_per_component():
    s = System(1)
    for seq in (250, 251, 254, 255, 0, 2):     # 252, 253 and 1 lost; 255 → 0 is the wrap
        s.count_seq(1, seq)
    for seq in (200, 201):                     # another component: its own counter
        s.count_seq(154, seq)
    s.count_seq(1, 200)                        # a backward jump (a restart, a reorder): not a loss
    assert s.lost == 3 and s.received == 9


def test_listener_takes_a_vehicles_state_and_telemetry_only_from_its_autopilot_component():
    """GIVEN a Listener on loopback and system 1 sending from its autopilot (component 1), from component 2 (a
    companion computer: ATTITUDE, HIGHRES_IMU, an armed autopilot-looking HEARTBEAT, a STATUSTEXT) and from a
    GCS component (190: a GCS HEARTBEAT)
    WHEN one datagram holds all of them
    THEN the items handed on are the autopilot's ATTITUDE and HEARTBEAT, the STATUSTEXT and the GCS heartbeat;
    component 2's telemetry and heartbeat are counted rx_other_component; the system's heartbeat (armed
    state, autopilot) is the autopilot's; no message counts as lost (component 2's sequence is still kept)."""
    import socket

    from gcs_estimator.link.listener import Listener

    lst = Listener("udpin:127.0.0.1:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        ap, comp2, gcs = (M.MAVLink(None, srcSystem=1, srcComponent=c) for c in (1, 2, 190))

        def pack(mav, msg):
            b = msg.pack(mav)
            mav.seq = (mav.seq + 1) & 0xFF
            return b
        frames = [pack(comp2, comp2.attitude_encode(100, 0.9, 0.0, 0.0, 0.0, 0.0, 0.0)),
                  pack(comp2, comp2.highres_imu_encode(100_000, 0, 0, -9.8, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 63, 0)),
                  pack(comp2, comp2.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4,
                                                     M.MAV_MODE_FLAG_SAFETY_ARMED, 0, 4)),
                  pack(comp2, comp2.statustext_encode(6, b"companion up")),
                  pack(gcs, gcs.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4)),
                  pack(ap, ap.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 3)),
                  pack(ap, ap.attitude_encode(100, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0))]
        tx.sendto(b"".join(frames), lst.local_address)
        items = lst.poll(1.0)
    finally:
        tx.close()
        lst.close()
    got = [(it.compid, it.msg_id) for it in items]
    assert got == [(2, M.MAVLINK_MSG_ID_STATUSTEXT), (190, M.MAVLINK_MSG_ID_HEARTBEAT),
                   (1, M.MAVLINK_MSG_ID_HEARTBEAT), (1, M.MAVLINK_MSG_ID_ATTITUDE)]
    assert items[-1].values[1] == pytest.approx(0.2)
    assert lst.counts["rx_other_component"] == 3 and lst.counts["rx_messages"] == 4
    s = lst.systems[1]
    assert s.armed is False and s.autopilot_compid == 1 and s.is_vehicle
    assert s.lost == 0 and s.received == 7


def test_dashboard_file_holds_the_identified_figures_and_events(tmp_path, flight):
    from gcs_estimator.outputs.dashboard import entity_paths, load_scalars
    from gcs_estimator.outputs.listen_dashboard import ListenDashboard

    res = identify(flight, V.airframe(max_thrust=True))
    d = ListenDashboard(tmp_path, "off")
    d.log_estimates(3, 10.0, res)
    d.log_estimates(3, 11.0, res)
    d.log_event("[sys 3] heard")
    d.close()
    paths = entity_paths(tmp_path / "dashboard.rrd")
    assert {"/sysid-3/ixx/estimate", "/sysid-3/mass/plus_2sigma", "/sysid-3/tau_ms/estimate", "/events"} <= paths
    assert "/sysid-3/tmax/estimate" not in paths                      # given, not identified
    t, v = load_scalars(tmp_path / "dashboard.rrd")["/sysid-3/ixx/estimate"]
    assert list(t) == [10.0, 11.0] and v[0] == pytest.approx(res.inertia_kg_m2[0].value)
