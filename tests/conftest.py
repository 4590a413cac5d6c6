"""Shared pytest setup: MAVLink 2 from the first packet, and make the repo importable as-is."""
import os
import sys
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# Tests whose assertions are wall-clock timings measured at the other end of a socket (a retry's spacing, a
# silence of 50 ms, a take-off acknowledged within a deadline) or
# that fly a real-time vehicle whose samples are stamped when heard (listen with rotor speed), or a proxy in the middle: `make test` runs the rest on two xdist workers
# and then these alone (`-m serial`), so that a flight on the other core cannot move the times they measure.
# Each entry is a node id prefix; tests/test_serial_list.py checks that every entry still names a test.
SERIAL = (
    "tests/test_service_arming.py::",
    "tests/test_service_e2e.py::test_vehicle_that_stops_answering_gives_link_lost",
    "tests/test_listen_e2e.py::test_two_vehicles_two_folders_a_hover_leaves_the_inertia_invalid_and_link_loss_ends",
    "tests/test_results_worker.py::test_the_loop_side_calls_do_not_wait_for_the_writer",
    "tests/test_mavproxy_signing.py::",
    "tests/test_mavproxy.py::test_service_identifies_iyy_with_mavproxy_in_the_middle",
    "tests/test_listen_rpm.py::test_listen_reads_rotor_speed_within_the_floors",
    "tests/test_bad_link.py::test_a_telemetry_outage_in_real_time_is_a_gap_not_a_bias",
    "tests/test_bad_link.py::test_pitch_inertia_converges_through_a_bad_link_in_real_time",
)


def pytest_collection_modifyitems(config, items):
    import pytest
    for item in items:
        if item.nodeid.startswith(SERIAL):
            item.add_marker(pytest.mark.serial)
