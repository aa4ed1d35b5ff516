"""
A minimal client of the Foxglove WebSocket protocol for the tests.

It offers the protocol's two subprotocol names: ``foxglove.sdk.v1``, which the foxglove-sdk
server requires, and the older ``foxglove.websocket.v1``, with the same messages.

It connects to a server on this machine, waits until the server advertises a topic, subscribes to
that channel and returns the first message data it gets: the opcode 0x01 binary frame is the
opcode (uint8), the subscription id (uint32), the log time (uint64, ns), then the payload (the
message as the channel's encoding has it: CDR for a ROS 2 topic). Every wait is bounded.
"""
import json
import struct
import time

from websockets.exceptions import WebSocketException
from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA = 0x01
_MESSAGE_HEADER = struct.Struct('<BIQ')


def connect_when_up(url, timeout_s):
    """Connect to the server at ``url`` once it accepts (bounded: ``timeout_s``)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return connect(url, subprotocols=SUBPROTOCOLS, open_timeout=5, max_size=None,
                           compression=None)
        except (OSError, WebSocketException):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def first_message(url, topic, timeout_s):
    """
    Subscribe to ``topic`` on the server at ``url`` and return its first message.

    :returns: ``(channel, log time (ns), payload bytes)``.
    """
    deadline = time.monotonic() + timeout_s
    with connect_when_up(url, timeout_s) as ws:
        channel = None
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if channel is None and message.get('op') == 'advertise':
                    channel = next((c for c in message['channels'] if c['topic'] == topic), None)
                    if channel is not None:
                        subscription = {'id': 1, 'channelId': channel['id']}
                        ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [subscription]}))
                continue
            opcode, subscription, log_time_ns = _MESSAGE_HEADER.unpack_from(frame)
            if opcode == MESSAGE_DATA and subscription == 1:
                return channel, log_time_ns, bytes(frame[_MESSAGE_HEADER.size:])
    raise AssertionError(f'no message of {topic} from {url} within {timeout_s:g} s '
                         f'({"advertised" if channel else "never advertised"})')
