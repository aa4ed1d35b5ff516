"""
Only the run's own publishers: a node's inputs admitted by the DDS participant that sent them.

Without DDS Security (the PyPI Fast DDS build has no ``builtin.PKI-DH`` plugin) anyone on the run's
ROS domain can publish a vehicle's ``predecessor_control`` or a vehicle's ``control`` and be used.
:class:`RunAdmission` makes a node of a run (a ``run_id``, platoon_ros.nodes.membership) accept
the messages of an input only from the DDS participants (processes) that said on /platoon/ready
that they are ready for that run, and count the rest as refused (docs/attacks.md says what this
does and does not protect against).

Who sent a message
    rmw gives each taken message the GID of the writer that sent it
    (``rmw_message_info_t.publisher_gid``: with Fast DDS the writer's 16-byte GUID, whose first
    12 bytes are its participant's GUID prefix, one participant per process), but rclpy 7.1 (the
    Jazzy wheels, pinned in requirements.txt) drops it: its MessageInfo has no ``publisher_gid``
    (ros2/rclpy PR 1466 added it for Rolling), and its executors take a subscription's messages
    themselves: an executor subclass overriding the Python executors' private
    ``Executor._take_subscription`` would not do, as rclpy's EventsExecutor (this project's
    default, platoon_ros.nodes.spin) takes them in C++ and never calls it. So an admitted input is
    not an rclpy Subscription but a :class:`GidSubscription`: an rclpy Waitable (public API: the
    EventsExecutor and the SingleThreadedExecutor both run them) that owns the rcl subscription
    (the private ``rclpy._rclpy_pybind11.Subscription``, made as ``Node.create_subscription``
    makes it) and takes each message with ``rcl_take_serialized_message`` through ctypes (the
    structs below are Jazzy's rmw/rcutils layouts), which returns the CDR bytes (the same bytes as
    rclpy's raw take) and the rmw message info with the publisher's GID. Its callback gets the
    message as rclpy would give it (the bytes with ``raw=True``, else the deserialized message)
    and that GID. Both private pieces are rclpy 7.1's: requirements.txt pins it.

Which participants are the run's
    The ready announcements on /platoon/ready (key: the node's fully qualified name, value: its run
    id), taken the same way: the participant that published one with this node's run id is the
    run's, from then on; a node takes part only once each admitted input has a publisher of the
    run (:meth:`RunAdmission.has_run_publisher`). A message from any other participant is held, in
    order, for at most :data:`HOLD_S` (a node restarted mid-run may send data before its ready
    announcement reaches this node: not refused then, delivered when the announcement comes), then
    refused: not delivered, counted per topic (:attr:`Admission.refused`), the first one of each
    topic logged.
    A node without a ``run_id`` (started by hand, ``ros2 launch``, ``platoon replay``) follows no
    run and admits every publisher: its inputs are plain rclpy subscriptions.
"""
from collections import Counter, deque
import ctypes
import functools
import time

from diagnostic_msgs.msg import KeyValue
from platoon_ros.nodes import interfaces as ifc
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.type_support import check_is_valid_msg_type
from rclpy.waitable import NumberOfEntities, Waitable

#: How long a message from a participant that has not (yet) said it is ready for the run is held
#: before it is refused (s, wall). At the start no planned message is held: a vehicle says it is
#: ready, and the plant starts the run, only once each of their admitted inputs has a publisher
#: of the run (:meth:`RunAdmission.has_run_publisher`). Later, a node restarted by platoon rejoin
#: may send data a moment before its ready announcement (latched, matched with its other
#: endpoints) arrives.
HOLD_S = 2.0
#: At most this many messages are held per node; beyond, the oldest is refused at once.
MAX_HELD = 1000
#: How often a node refuses the messages it has held for HOLD_S when none arrives (s, wall).
EXPIRE_PERIOD_S = 1.0
#: Bytes of a publisher GID that name its participant (Fast DDS: the GUID prefix).
PARTICIPANT_BYTES = 12
#: rmw_gid_t's data size (RMW_GID_STORAGE_SIZE in Jazzy's rmw/types.h).
GID_BYTES = 16
#: rcl's return codes: success, and a take that found no message.
_RCL_RET_OK = 0
_RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401


def participant_of(gid: bytes) -> bytes:
    """Return the participant (GUID prefix) of a publisher GID."""
    return bytes(gid[:PARTICIPANT_BYTES])


class Admission:
    """
    Which participants' messages a node of run ``run_id`` delivers (module docstring).

    Plain Python: :meth:`on_ready` with each announcement on /platoon/ready, :meth:`offer` with
    each message of an admitted input.

    :param run_id: the node's run.
    :param warn: called with one line when a topic's first message is refused.
    :param hold_s: :data:`HOLD_S`; ``max_held``: :data:`MAX_HELD`.
    :param clock: the time (s), monotonic.
    """

    def __init__(self, run_id: str, warn=None, hold_s: float = HOLD_S, max_held: int = MAX_HELD,
                 clock=time.monotonic) -> None:
        self.run_id = run_id
        self.members: set[bytes] = set()
        #: topic -> messages refused (from a participant that never said it is of the run)
        self.refused: Counter = Counter()
        self._warn = warn
        self._hold_s, self._max_held, self._clock = hold_s, max_held, clock
        self._held: deque = deque()  # (since (s), topic, participant, deliver), oldest first

    def on_ready(self, gid: bytes, run_id: str) -> None:
        """Admit the participant of publisher ``gid`` if it announced it is ready for this run."""
        participant = participant_of(gid)
        if run_id != self.run_id or participant in self.members:
            return
        self.members.add(participant)
        held, self._held = self._held, deque()
        for entry in held:
            if entry[2] == participant:
                entry[3]()
            else:
                self._held.append(entry)

    def offer(self, topic: str, gid: bytes, deliver) -> None:
        """
        Deliver a message of ``topic`` from publisher ``gid`` if its participant is the run's.

        ``deliver()`` runs the node's callback with it: now, later (held) or never (refused).
        """
        participant = participant_of(gid)
        if participant in self.members:
            deliver()
            return
        self._held.append((self._clock(), topic, participant, deliver))
        if len(self._held) > self._max_held:
            self._refuse(self._held.popleft())
        self.expire()

    def expire(self) -> None:
        """Refuse the messages held for :data:`HOLD_S` or more."""
        now = self._clock()
        while self._held and now - self._held[0][0] >= self._hold_s:
            self._refuse(self._held.popleft())

    @property
    def held(self) -> int:
        """How many messages wait for their participant to say it is of the run."""
        return len(self._held)

    def _refuse(self, entry) -> None:
        _, topic, participant, _ = entry
        self.refused[topic] += 1
        if self.refused[topic] == 1 and self._warn is not None:
            self._warn(
                f'{topic}: refused a message from DDS participant {participant.hex()}, which has '
                f'not said on {ifc.READY} that it is of run {self.run_id}; counted on '
                '/diagnostics, further ones are not logged')


class GidSubscription(Waitable):
    """
    A subscription whose callback gets each message and its publisher's GID (module docstring).

    Made like ``node.create_subscription`` (the node's default callback group; relative topic names
    resolve in the node's namespace) and added to the node as a Waitable; :meth:`destroy` it
    before the node is destroyed. Callback: ``callback(message, gid)``, the message as bytes with
    ``raw``, else deserialized; ``gid`` the publisher's GID (16 bytes).
    """

    def __init__(self, node: Node, msg_type, topic: str, callback, qos: QoSProfile,
                 raw: bool = False) -> None:
        super().__init__(node.default_callback_group)
        check_is_valid_msg_type(msg_type)
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                              qos.get_c_qos_profile())
        self.node, self.msg_type, self.raw, self.callback = node, msg_type, raw, callback
        self.topic_name = self.handle.get_topic_name()
        self._take = _SerializedTake()
        self._index = None
        node.add_waitable(self)

    def get_publisher_count(self) -> int:
        """Return how many publishers the subscription is matched with."""
        with self.handle:
            return self.handle.get_publisher_count()

    # --- the Waitable API ------------------------------------------------------------------------
    def is_ready(self, wait_set) -> bool:
        """Return whether the wait set says a message is there."""
        return self._index is not None and wait_set.is_ready('subscription', self._index)

    def take_data(self):
        """Take one message: ``(CDR bytes, publisher GID)``, or None."""
        with self.handle:
            return self._take.take(self.handle.pointer, self.topic_name)

    async def execute(self, taken_data) -> None:
        """Run the callback with the message taken."""
        if taken_data is None:
            return
        data, gid = taken_data
        self.callback(data if self.raw else deserialize_message(data, self.msg_type), gid)

    def get_num_entities(self) -> NumberOfEntities:
        """One subscription."""
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set) -> None:
        """Add the subscription to the wait set."""
        with self.handle:
            self._index = wait_set.add_subscription(self.handle)

    def __enter__(self):
        """Keep the subscription alive while an executor waits on it."""
        self.handle.__enter__()

    def __exit__(self, t, v, tb):
        """Let the subscription be destroyed again."""
        self.handle.__exit__(t, v, tb)

    def destroy(self) -> None:
        """Remove the subscription from its node and destroy it (idempotent)."""
        if self._take is None:
            return
        self.node.remove_waitable(self)
        self.handle.destroy_when_not_in_use()
        self._take.close()
        self._take = None


class RunAdmission:
    """
    A node's admitted inputs: only from the participants of its run (module docstring).

    :param node: the node; ``run_id`` its run (empty: no run, every publisher is admitted).
    :param hold_s: :data:`HOLD_S`.
    """

    def __init__(self, node: Node, run_id: str, hold_s: float = HOLD_S) -> None:
        self.node = node
        self.admission = (Admission(run_id, node.get_logger().warning, hold_s) if run_id
                          else None)
        self._subscriptions: list[GidSubscription] = []
        self._with_run_publisher: set[str] = set()  # topics (:meth:`has_run_publisher`)
        if self.admission is not None:
            self._subscriptions.append(GidSubscription(
                node, KeyValue, ifc.READY,
                lambda msg, gid: self.admission.on_ready(gid, msg.value), ifc.READY_QOS))
            node.create_timer(EXPIRE_PERIOD_S, self.admission.expire, clock=rclpy.clock.Clock())

    def subscribe(self, msg_type, topic: str, callback, qos: QoSProfile, raw: bool = False):
        """
        Subscribe ``callback(message)`` to ``topic``, for the run's participants' messages only.

        :return: the subscription (a GidSubscription; an rclpy Subscription without a run), with
            ``get_publisher_count()``.
        """
        if self.admission is None:
            return self.node.create_subscription(msg_type, topic, callback, qos, raw=raw)
        admission = self.admission

        def offer(message, gid):
            admission.offer(subscription.topic_name, gid, functools.partial(callback, message))
        subscription = GidSubscription(self.node, msg_type, topic, offer, qos, raw)
        self._subscriptions.append(subscription)
        return subscription

    def has_run_publisher(self, subscription) -> bool:
        """
        Return whether a publisher of the subscription's topic belongs to the run.

        One whose participant said it is ready for the run (always true without a run): what a
        node waits for before it takes part, so that none of the run's first messages is held.
        """
        if self.admission is None:
            return subscription.get_publisher_count() > 0
        topic = subscription.topic_name
        if topic not in self._with_run_publisher and any(
                participant_of(bytes(info.endpoint_gid)) in self.admission.members
                for info in self.node.get_publishers_info_by_topic(topic)):
            self._with_run_publisher.add(topic)  # once found, not looked up again
        return topic in self._with_run_publisher

    def refused(self, topic: str) -> int:
        """Return how many messages of ``topic`` (its full name) were refused."""
        return 0 if self.admission is None else self.admission.refused[topic]

    def destroy(self) -> None:
        """Destroy the admitted subscriptions (before the node)."""
        for subscription in self._subscriptions:
            subscription.destroy()


class _Allocator(ctypes.Structure):
    """rcutils_allocator_t."""

    _fields_ = [(name, ctypes.c_void_p)
                for name in ('allocate', 'deallocate', 'reallocate', 'zero_allocate', 'state')]


class _Uint8Array(ctypes.Structure):
    """rcutils_uint8_array_t, i.e. rcl_serialized_message_t."""

    _fields_ = [('buffer', ctypes.POINTER(ctypes.c_uint8)), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _Gid(ctypes.Structure):
    """rmw_gid_t."""

    _fields_ = [('implementation_identifier', ctypes.c_char_p),
                ('data', ctypes.c_uint8 * GID_BYTES)]


class _MessageInfo(ctypes.Structure):
    """rmw_message_info_t (Jazzy)."""

    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64),
                ('reception_sequence_number', ctypes.c_uint64), ('publisher_gid', _Gid),
                ('from_intra_process', ctypes.c_bool)]


@functools.cache
def _libraries():
    """Return (librcl, librcutils), loaded by rclpy already, with the signatures used here."""
    rcl, rcutils = ctypes.CDLL('librcl.so'), ctypes.CDLL('librcutils.so')
    rcutils.rcutils_get_default_allocator.restype = _Allocator
    rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t,
                                                 ctypes.POINTER(_Allocator)]
    rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
    rcl.rcl_take_serialized_message.argtypes = [
        ctypes.c_void_p, ctypes.POINTER(_Uint8Array), ctypes.POINTER(_MessageInfo),
        ctypes.c_void_p]
    rcl.rcl_take_serialized_message.restype = ctypes.c_int
    return rcl, rcutils


class _SerializedTake:
    """A serialized-message buffer (grown by rmw as needed) and the message info of each take."""

    def __init__(self) -> None:
        self._rcl, self._rcutils = _libraries()
        self._buffer, self._info = _Uint8Array(), _MessageInfo()
        allocator = self._rcutils.rcutils_get_default_allocator()
        if self._rcutils.rcutils_uint8_array_init(ctypes.byref(self._buffer), 0,
                                                  ctypes.byref(allocator)) != _RCL_RET_OK:
            raise MemoryError('rcutils_uint8_array_init failed')

    def take(self, subscription_pointer: int, topic: str):
        """
        Take one message of the rcl subscription: ``(CDR bytes, GID)``, or None if none.

        :raises RuntimeError: rcl failed (its return code and ``topic`` named).
        """
        status = self._rcl.rcl_take_serialized_message(
            subscription_pointer, ctypes.byref(self._buffer), ctypes.byref(self._info), None)
        if status == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if status != _RCL_RET_OK:
            self._rcutils.rcutils_reset_error()
            raise RuntimeError(f'{topic}: rcl_take_serialized_message failed (rcl_ret_t {status})')
        return (ctypes.string_at(self._buffer.buffer, self._buffer.buffer_length),
                bytes(self._info.publisher_gid.data))

    def close(self) -> None:
        """Free the buffer."""
        self._rcutils.rcutils_uint8_array_fini(ctypes.byref(self._buffer))
