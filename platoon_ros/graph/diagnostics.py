"""The run monitor's diagnostics: the last /diagnostics status of each node of the run."""


class Diagnostics:
    """
    Keeps the last status of each name on /diagnostics in :attr:`statuses`.

    ``statuses``: name (``platoon/plant``, ``platoon/vehicle_1``...) -> its key/value pairs, as
    text; what the run's health is computed from (platoon_ros.core.health).

    :param node: the run monitor's rclpy node.
    """

    def __init__(self, node):
        from platoon_ros.nodes import interfaces as ifc
        self.statuses = {}
        node.create_subscription(ifc.MESSAGE_TYPES[ifc.DIAGNOSTICS], ifc.DIAGNOSTICS,
                                 self._on_diagnostics, ifc.DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            self.statuses[status.name] = {kv.key: kv.value for kv in status.values}
