"""
The run monitor's ready barrier: which nodes have said on /platoon/ready that they are ready.

Each node of a run announces itself on /platoon/ready (its fqn and the run id) once every one of
its endpoints is matched (platoon_ros.nodes.membership); the plant waits for those of its
``ready_nodes`` parameter, the run monitor among them, which says so last (:meth:`announce`).
"""
from collections import Counter


class ReadyBarrier:
    """
    The announcements on /platoon/ready of one run, counted per node.

    :param node: the run monitor's rclpy node.
    :param run_id: the run's id: an announcement of another run is not counted.
    """

    def __init__(self, node, run_id):
        from diagnostic_msgs.msg import KeyValue
        from platoon_ros.nodes import interfaces as ifc
        self._node, self._ifc, self._key_value = node, ifc, KeyValue
        self.run_id = run_id
        # fqn -> announcements of this run (a restarted node announces again)
        self.counts = Counter()
        self.expected = []
        node.create_subscription(KeyValue, ifc.READY, self._on_ready, ifc.READY_QOS)

    def _on_ready(self, msg):
        if msg.value == self.run_id:
            self.counts[msg.key] += 1

    def expect(self, specs):
        """Take the nodes (NodeSpecs) of the run: the plant's ``ready_nodes`` are awaited."""
        self.expected = [fqn for spec in specs for fqn in spec.parameters.get('ready_nodes', [])]

    def not_ready(self):
        """Return the nodes the plant waits for that have not said on /platoon/ready so."""
        return [fqn for fqn in self.expected if not self.counts[fqn]]

    def announce(self, fqn):
        """Say on /platoon/ready that node ``fqn`` (the monitor's own) is ready for the run."""
        self._node.create_publisher(self._key_value, self._ifc.READY, self._ifc.READY_QOS).publish(
            self._key_value(key=fqn, value=self.run_id))
