"""
Membership of a platoon run: which run a node belongs to, when it is ready, when it leaves.

``platoon run`` gives every node of its plan the parameter ``run_id`` (new for each run) and
announces the run on /platoon/run (interfaces.RUN: the run id and ``running``, then ``ended``),
latched for as long as it lives. Every node makes one :class:`RunMembership` in its
``__init__``; with a ``run_id`` the node

- takes part in that run only: if /platoon/run announces another run and not its own, or does
  not announce its own within ``join_timeout_s`` (:data:`JOIN_TIMEOUT_S` by default), it exits
  with :data:`REFUSED_STATUS` and an error naming both runs (a node left over from an earlier
  run, restarted with the wrong command, or started on the wrong ROS domain);
- leaves when its run ends: when /platoon/run says ``ended`` (within 2 s of the end), or when that
  topic's writer loses its liveliness (``platoon run`` killed; interfaces.RUN_LEASE_S) and the
  process that started the node is gone too, or the liveliness stays lost for :data:`RUN_GONE_S`
  (a starved ``platoon run`` on a loaded machine gets it back), it exits with status 0. A vehicle
  restarted by hand (``platoon rejoin``) so never outlives its run.

Every node says once that it is ready (:meth:`RunMembership.announce_ready`, on /platoon/ready: its
name and run id) when it has what it needs to take part and has heard its run (so that it will hear
the run's end, even on a loaded machine where discovery takes seconds); the plant starts the run
once every node of its ``ready_nodes`` has (:meth:`RunMembership.ready_nodes`). Without a
``run_id`` (a node started by hand, ``ros2 launch``) a node follows no run and announces itself
with an empty id.

Test hook: the environment variable ``PLATOON_TEST_READY_DELAY=<node fqn>=<seconds>`` makes
that one node block for that long (as a slow start-up would: its subscriptions exist, its
callbacks wait) just before it announces that it is ready (test/graph/test_run_membership.py).
"""

import os
import time

from diagnostic_msgs.msg import KeyValue
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.parameters import declare
from platoon_ros.nodes.spin import request_shutdown
import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

#: How long a node with a ``run_id`` waits to hear its run announced before it refuses to take part
#: (s, wall): discovery on a loaded machine, with the announcement latched before the nodes start.
JOIN_TIMEOUT_S = 20.0
#: How often a node that waits for its endpoints to match before it says it is ready checks them
#: (s, wall).
READY_POLL_S = 0.05
#: How long /platoon/run may stay without liveliness while the process that started the node is
#: still there (a lease lapsed on a loaded machine) before the node leaves (s, wall).
RUN_GONE_S = 10.0
#: Exit status of a node that refuses to take part in a run that is not its own.
REFUSED_STATUS = 4
#: The test hook's environment variable (module docstring).
READY_DELAY_VARIABLE = 'PLATOON_TEST_READY_DELAY'


class RunMembership:
    """
    A node's membership of the run of its ``run_id`` parameter (module docstring).

    :param node: the node; its ``exit_code`` attribute is set when it refuses a run.
    """

    def __init__(self, node: Node) -> None:
        self.node = node
        self.run_id = declare(
            node, 'run_id', '', 'the platoon run this node belongs to (set by platoon run); '
            'empty: none, the node follows no run')
        self.fqn = node.get_fully_qualified_name()
        self._ready_pub = None
        self._want_ready = False
        self._ready: set[str] | None = None
        self._runs: dict[str, str] = {}
        self._left = False
        self._parent_pid = os.getppid()  # platoon run, for a node it started
        self._gone_timer = None
        self.join_timeout_s = declare(
            node,
            'join_timeout_s',
            JOIN_TIMEOUT_S,
            'how long the node waits to hear its run announced on /platoon/run '
            'before it refuses to take part (s, wall); platoon run gives a large plan longer',
            1.0,
            3600.0,
        )
        if not self.run_id:
            return
        node.create_subscription(
            KeyValue, ifc.RUN, self._on_run, ifc.RUN_QOS,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))
        self._join_timer = node.create_timer(self.join_timeout_s, self._join_timed_out,
                                             clock=rclpy.clock.Clock())

    # --- following the run -----------------------------------------------------------------------
    def _on_run(self, msg: KeyValue) -> None:
        self._runs[msg.key] = msg.value
        own = self._runs.get(self.run_id)
        if own == ifc.RUN_ENDED:
            self._leave(0, f'run {self.run_id} ended; leaving')
        elif own is None and msg.value == ifc.RUN_RUNNING:
            self._leave(
                REFUSED_STATUS,
                f'{ifc.RUN} announces run {msg.key}, not run {self.run_id} of this node: '
                'not taking part (a node of another run, or on the wrong ROS domain)')
        elif own is not None:
            self._join_timer.cancel()
            if self._want_ready:
                self._publish_ready()

    def _on_liveliness(self, info) -> None:
        """
        Leave when platoon run is gone.

        That is when /platoon/run lost its liveliness and the process that started this node is
        gone too, or the liveliness stays lost for RUN_GONE_S.

        On a heavily loaded machine the lease can lapse while platoon run still runs (its DDS
        thread got no CPU in time); the liveliness then comes back.
        """
        if info.alive_count and self._gone_timer is not None:
            self._gone_timer.cancel()
            self._gone_timer = None
            self.node.get_logger().warning(f'{ifc.RUN} is alive again: staying in the run')
            return
        if info.alive_count or self.run_id not in self._runs:
            return
        if os.getppid() != self._parent_pid:
            self._leave(0, f'run {self.run_id}: platoon run is gone ({ifc.RUN} lost its '
                        'liveliness); leaving')
        elif self._gone_timer is None:
            self.node.get_logger().warning(
                f'{ifc.RUN} lost its liveliness but the process that started this node is still '
                f'there: leaving unless it comes back within {RUN_GONE_S:g} s')
            self._gone_timer = self.node.create_timer(RUN_GONE_S, self._gone,
                                                      clock=rclpy.clock.Clock())

    def _gone(self) -> None:
        self._leave(0, f'run {self.run_id}: platoon run is gone ({ifc.RUN} lost its liveliness '
                    f'for {RUN_GONE_S:g} s); leaving')

    def _join_timed_out(self) -> None:
        self._join_timer.cancel()
        if self.run_id not in self._runs:
            self._leave(
                REFUSED_STATUS,
                f'run {self.run_id} was not announced on {ifc.RUN} within '
                f'{self.join_timeout_s:g} s: not taking part (is it over?)',
            )

    def _leave(self, status: int, reason: str) -> None:
        if self._left:
            return
        self._left = True
        if status:
            self.node.get_logger().error(reason)
        else:
            self.node.get_logger().info(reason)
        self.node.exit_code = max(getattr(self.node, 'exit_code', 0), status)
        request_shutdown(self.node.context)

    # --- readiness -------------------------------------------------------------------------------
    @property
    def joined(self) -> bool:
        """
        Whether the node has heard its run announced (always, without a ``run_id``).

        Only then will it hear the run's end.
        """
        return not self.run_id or self.run_id in self._runs

    def announce_ready(self) -> None:
        """
        Say on /platoon/ready that this node has everything it needs to take part.

        As soon as it has also heard its run (:attr:`joined`); once, later calls do nothing.
        """
        if self._want_ready:
            return
        self._want_ready = True
        delay_s = _test_ready_delay_s(self.fqn)
        if delay_s:
            self.node.get_logger().warning(
                f'test hook {READY_DELAY_VARIABLE}: blocking {delay_s:g} s before '
                'announcing that this node is ready')
            time.sleep(delay_s)
        if self.joined:
            self._publish_ready()

    def _publish_ready(self) -> None:
        if self._ready_pub is None:
            self._ready_pub = self.node.create_publisher(KeyValue, ifc.READY, ifc.READY_QOS)
            self._ready_pub.publish(KeyValue(key=self.fqn, value=self.run_id))

    def ready_nodes(self) -> set[str]:
        """
        Return the fully qualified names of the nodes of this node's run that said they are ready.

        The set fills as their announcements arrive (the subscription is made on the first call).
        """
        if self._ready is None:
            self._ready = set()
            self.node.create_subscription(KeyValue, ifc.READY, self._on_ready, ifc.READY_QOS)
        return self._ready

    def _on_ready(self, msg: KeyValue) -> None:
        if msg.value == self.run_id:
            self._ready.add(msg.key)


def _test_ready_delay_s(fqn: str) -> float:
    """Return the test hook's delay for node ``fqn`` (s; 0 unless the hook names it)."""
    name, _, seconds = os.environ.get(READY_DELAY_VARIABLE, '').rpartition('=')
    return float(seconds) if name == fqn else 0.0
