"""
``platoon run --foxglove PORT``: a Foxglove WebSocket client receives the live graph's messages.

The run is short and realtime (every node in one process): it lasts its duration in wall time
however loaded the machine is (a lockstep run of a few seconds was over, at a load of 15, before
the client had subscribed). It runs at half the pace this machine holds for one process per node
(test.machine.graph_pace; composed is the cheaper layout): at ``--pace auto`` the live view's
serving is load beyond the calibrated plan, and beside other engineers' work (load 24) a run
slipped, INVALID, which is the machine's and not what this test is about. The graph's topics
exist, and are advertised, from its start-up on, so the client connects, sees /vehicle_1/gap
advertised, subscribes and decodes a message of it while the run goes on.
"""
import math
import socket
import sys
from test.foxglove_client import first_message
from test.machine import graph_pace, scaled

from platoon_ros.graph.exit_status import ExitStatus
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Range

pytestmark = pytest.mark.slow

PLATOON = [sys.executable, '-m', 'platoon_ros.cli.main']
#: Long enough for the client to subscribe after the graph is up, short for the suite (s,
#: simulated: DURATION_S / pace of wall time).
DURATION_S = 2.5
CLIENT_TIMEOUT_S = 90.0


def free_port():
    """Return a TCP port of 127.0.0.1 that nothing listens on now."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


@pytest.mark.realtime
def test_a_websocket_client_decodes_a_live_gap_message(process_group, tmp_path):
    port, pace = free_port(), graph_pace() / 2
    child = process_group.start('run', PLATOON + [
        'run', 'paper_baseline', '--composed', '--mode', 'realtime', '--duration',
        str(DURATION_S), '--pace', f'{pace:g}', '--force-pace',
        '--run-dir', str(tmp_path / 'run'), '--foxglove', str(port)])
    channel, log_time_ns, payload = first_message(f'ws://127.0.0.1:{port}', '/vehicle_1/gap',
                                                  scaled(CLIENT_TIMEOUT_S))
    assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == (
        'cdr', 'sensor_msgs/msg/Range', 'ros2msg')
    gap = deserialize_message(payload, Range)
    assert gap.header.frame_id == 'vehicle_1/lidar' and math.isfinite(gap.range) and gap.range > 0
    assert log_time_ns > 0
    # The live view is what this tests: a run the machine slipped ends INVALID (its own status),
    # served as any other (once in make test: 3 of a vehicle's 187 readings late at pace 0.1).
    assert child.wait(DURATION_S / pace + scaled(60)) in (0, ExitStatus.INVALID), \
        child.output_tail(30)
    assert f'foxglove: ws://127.0.0.1:{port}' in child.stdout()
