"""
Test node that prints every /diagnostics status it receives as one JSON line on stdout.

Each line is ``{"wall_s": ..., "name": ..., "level": ..., "message": ..., "values": {key: value}}``
with ``wall_s`` the wall time of reception (``time.time()``); ``listening`` is printed first,
once the subscription exists. Run it where a test cannot join the graph itself, e.g. inside a
test host (test/hosts.py), and read its stdout file with :func:`read_statuses`.
"""
import json
from pathlib import Path
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.spin import parse_node_args, run_nodes
import rclpy
from rclpy.node import Node


class DiagnosticsProbe(Node):
    """The node described in the module docstring."""

    def __init__(self) -> None:
        super().__init__('diagnostics_probe')
        self.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS, self.on_diagnostics,
                                 ifc.DIAGNOSTICS_QOS)
        print('listening', flush=True)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        wall_s = time.time()
        for status in msg.status:
            print(
                json.dumps({
                    'wall_s': wall_s,
                    'name': status.name,
                    'level': int.from_bytes(status.level, 'little'),
                    'message': status.message,
                    'values': {
                        kv.key: kv.value
                        for kv in status.values
                    }
                }), flush=True)


def read_statuses(stdout_path: Path, name: str) -> list[dict]:
    """Return the statuses named ``name`` in a probe's stdout file, in the order they arrived."""
    statuses = []
    for line in Path(stdout_path).read_text(errors='replace').splitlines():
        if line.startswith('{'):
            status = json.loads(line)
            if status['name'] == name:
                statuses.append(status)
    return statuses


def main(args=None):
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    return run_nodes(lambda nodes: nodes.append(DiagnosticsProbe()))


if __name__ == '__main__':
    sys.exit(main())
