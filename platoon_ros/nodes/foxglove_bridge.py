"""
Serve the live graph's topics over the Foxglove WebSocket protocol (``foxglove-sdk``).

``platoon run --foxglove [PORT]`` adds this bridge to its own node's executor: every
``DISCOVERY_PERIOD_S`` it lists the graph's platoon topics (interfaces.RECORD_REGEX: every
per-vehicle topic, the plant's and ``platoon run``'s, /clock, /diagnostics; /plant/markers is the
3D scene) and advertises each new one as a channel, its schema the ROS 2 message definition
(``ros2msg``, as in a bag: platoon_ros.bag._schemas) and its messages CDR, as Foxglove's own ROS
bridge does. A topic is subscribed to (serialized, ``raw``; with a QoS that matches its
publishers, platoon_ros.bag.ros_qos) only while a Foxglove client subscribes to its channel, so
the bridge costs the run nothing until someone looks; each message is forwarded with its bytes
unchanged, its log time the wall time it arrived. The server listens on 127.0.0.1 only.
"""
import re
import threading
import time

import foxglove

from platoon_ros.bag import ros_qos
from platoon_ros.bag._schemas import message_definition
from platoon_ros.bag.decode import message_class
from platoon_ros.nodes import interfaces as ifc

#: The only address the server listens on: this machine.
HOST = '127.0.0.1'
#: Foxglove's default port.
DEFAULT_PORT = 8765
#: How often the bridge looks for new topics and for channels a client (un)subscribed (s, wall).
DISCOVERY_PERIOD_S = 0.2
#: History depth of the bridge's subscriptions.
QUEUE_DEPTH = 100


class _Subscribers(foxglove.ServerListener):
    """
    Count the clients of each channel (by topic).

    The server's thread writes, the executor's reads.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._counts = {}

    def on_subscribe(self, client, channel):
        with self._lock:
            self._counts[channel.topic] = self._counts.get(channel.topic, 0) + 1

    def on_unsubscribe(self, client, channel):
        with self._lock:
            self._counts[channel.topic] = max(0, self._counts.get(channel.topic, 0) - 1)

    def topics(self):
        """Return the topics at least one client subscribes to."""
        with self._lock:
            return {topic for topic, count in self._counts.items() if count}


class FoxgloveBridge:
    """
    The bridge of ``node``'s graph (an rclpy node spun by its caller) on ``port``.

    :raises OSError: the port cannot be listened on.
    """

    def __init__(self, node, port=DEFAULT_PORT):
        self.node = node
        self._context = foxglove.Context()
        self._listener = _Subscribers()
        try:
            self.server = foxglove.start_server(name='platoon_ros', host=HOST, port=port,
                                                context=self._context,
                                                server_listener=self._listener)
        except Exception as err:  # the SDK raises its own error types for a port in use
            raise OSError(f'--foxglove: cannot listen on {HOST}:{port}: {err}') from None
        self.port = self.server.port
        self._selected = re.compile(ifc.RECORD_REGEX)
        self._channels = {}       # topic -> foxglove.Channel
        self._subscriptions = {}  # topic -> rclpy subscription, while a client subscribes
        self._timer = node.create_timer(DISCOVERY_PERIOD_S, self._discover)

    @property
    def url(self):
        """Where Foxglove connects (Open connection, Foxglove WebSocket)."""
        return f'ws://{HOST}:{self.port}'

    def _discover(self):
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._channels or not self._selected.fullmatch(topic) or len(types) != 1:
                continue
            encoding, definition = message_definition(types[0])
            schema = foxglove.Schema(name=types[0], encoding=encoding, data=definition.encode())
            self._channels[topic] = foxglove.Channel(topic, message_encoding='cdr', schema=schema,
                                                     context=self._context)
        wanted = self._listener.topics() & self._channels.keys()
        for topic in wanted - self._subscriptions.keys():
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            channel = self._channels[topic]
            self._subscriptions[topic] = self.node.create_subscription(
                message_class(publishers[0].topic_type), topic,
                lambda data, channel=channel: channel.log(data, log_time=time.time_ns()),
                ros_qos.subscription_qos(publishers, QUEUE_DEPTH), raw=True)
        for topic in self._subscriptions.keys() - wanted:
            self.node.destroy_subscription(self._subscriptions.pop(topic))

    def close(self):
        """Stop serving and drop the subscriptions."""
        self.node.destroy_timer(self._timer)
        for subscription in self._subscriptions.values():
            self.node.destroy_subscription(subscription)
        self._subscriptions.clear()
        self.server.stop()
