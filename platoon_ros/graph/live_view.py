"""The run monitor's live view: the run's topics served to Foxglove while the run lasts."""
from platoon_ros.graph.errors import GraphError

#: The port of ``--foxglove`` without a value: Foxglove's default (its WebSocket connection's).
FOXGLOVE_PORT = 8765


def serve_foxglove(node, port):
    """
    Serve the run's topics to Foxglove on ``port`` of 127.0.0.1 from ``node`` while it spins.

    Returns a :class:`~platoon_ros.nodes.foxglove_bridge.FoxgloveBridge`, to close at the end.

    :raises GraphError: the port cannot be listened on.
    """
    from platoon_ros.nodes.foxglove_bridge import FoxgloveBridge
    try:
        bridge = FoxgloveBridge(node, port)
    except OSError as err:
        raise GraphError(str(err)) from None
    print(f'foxglove: {bridge.url} (in Foxglove: Open connection, Foxglove WebSocket)',
          flush=True)
    return bridge
