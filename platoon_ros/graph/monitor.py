"""
The run monitor: ``platoon run``'s own node on the run's domain.

It announces the run, sees the start and watches the run through its roles, each a module of its
own: the ready barrier (:mod:`~platoon_ros.graph.ready`), the foreign-node watch
(:mod:`~platoon_ros.graph.foreign`), the clock and progress (:mod:`~platoon_ros.graph.clock`), the
diagnostics (:mod:`~platoon_ros.graph.diagnostics`) and the live view
(:mod:`~platoon_ros.graph.live_view`).
"""
import os
import time

from platoon_ros.graph import interrupts
from platoon_ros.graph.clock import Clock
from platoon_ros.graph.diagnostics import Diagnostics
from platoon_ros.graph.discovery import CLIENT_VARIABLES, Discovery
from platoon_ros.graph.foreign import (FOREIGN_CHECK_S, ForeignNodes, ForeignWatch, NAMELESS,
                                       NAMELESS_GRACE_S)
from platoon_ros.graph.launcher import RunError
from platoon_ros.graph.live_view import serve_foxglove
from platoon_ros.graph.ready import ReadyBarrier

#: How long the graph may take to connect (s, wall), and how much longer for each process of the
#: run: on 2 cores each process takes about a second of CPU to start (Python, rclpy, discovery).
CONNECT_TIMEOUT_S = 60.0
CONNECT_PER_PROCESS_S = 1.5
#: How long ``platoon run`` listens on a new domain for nodes of other runs before the plant may
#: start (s, wall), while its own nodes start (which takes longer): discovery takes milliseconds on
#: a quiet machine, a second or more on a loaded one (the run's own check,
#: :meth:`RunMonitor.watch`, catches what this misses).
PROBE_S = 2.0
#: How long the end of the run may take to reach the nodes still there before platoon run leaves
#: the domain (s, wall).
END_ACK_TIMEOUT_S = 1.0


class RunMonitor:
    """
    The launcher's own node on the run's domain.

    It announces the run, sees the start, keeps the nodes' statuses and watches for nodes the run
    did not start.

    It publishes the scenario as YAML, latched on /platoon/scenario, and the run (its id,
    ``running``, then ``ended``: :meth:`end`) latched on /platoon/run, for as long as the run lasts
    (a recorder joining at any time records them; the nodes of the run follow /platoon/run,
    platoon_ros.nodes.membership). :meth:`wait_for_start` waits for the plant's /plant/start_time:
    the graph is connected. :meth:`watch` keeps the last /diagnostics status of each node in
    :attr:`statuses` and stops the run when a node it did not start publishes platoon topics.

    Its roles: :attr:`ready` (a :class:`~platoon_ros.graph.ready.ReadyBarrier`), :attr:`foreign`
    (a :class:`~platoon_ros.graph.foreign.ForeignWatch`), :attr:`clock` (a
    :class:`~platoon_ros.graph.clock.Clock`), :attr:`diagnostics` (a
    :class:`~platoon_ros.graph.diagnostics.Diagnostics`) and :meth:`serve_foxglove` (the live
    view).
    """

    def __init__(self, env, domain_id, scenario_yaml, run_id):
        os.environ.update({
            k: env[k]
            for k in ('AMENT_PREFIX_PATH', 'RMW_IMPLEMENTATION', 'FASTDDS_DEFAULT_PROFILES_FILE',
                      'FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                      'ROS_LOG_DIR')
        })
        for name in CLIENT_VARIABLES:  # the discovery of this run's domain, none other
            os.environ.pop(name, None)
            if name in env:
                os.environ[name] = env[name]
        self.discovery = Discovery('simple')
        from diagnostic_msgs.msg import KeyValue
        from platoon_ros.nodes import interfaces as ifc
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.task import Future
        from std_msgs.msg import String
        self._rclpy, self._ifc, self._key_value = rclpy, ifc, KeyValue
        self.domain_id, self.run_id = domain_id, run_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f'platoon_run_{run_id}', context=self.context)
        self.fqn = self.node.get_fully_qualified_name()
        self.node.create_publisher(String, ifc.SCENARIO,
                                   ifc.LATCHED_QOS).publish(String(data=scenario_yaml))
        self._run_pub = self.node.create_publisher(KeyValue, ifc.RUN, ifc.RUN_QOS)
        self._run_pub.publish(KeyValue(key=run_id, value=ifc.RUN_RUNNING))
        self._ended = False
        self._started = []
        self.node.create_subscription(ifc.MESSAGE_TYPES[ifc.START_TIME], ifc.START_TIME,
                                      self._started.append, ifc.LATCHED_QOS)
        self.ready = ReadyBarrier(self.node, run_id)
        self.foreign = ForeignWatch(self.node, self.ready)
        self.diagnostics = Diagnostics(self.node)
        self.clock = Clock(self.node, self.diagnostics)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        # spin() runs the callbacks of a given time: a future that never completes
        self._never = Future()

    @property
    def statuses(self):
        """Return the last /diagnostics status of each node: name -> its key/value pairs."""
        return self.diagnostics.statuses

    def serve_foxglove(self, port):
        """Serve the run's topics to Foxglove on ``port``: the live view (live_view)."""
        return serve_foxglove(self.node, port)

    def spin(self, duration_s):
        """Run the monitor's callbacks for ``duration_s`` (s); raise a pending Ctrl-C."""
        self.executor.spin_until_future_complete(self._never, timeout_sec=duration_s)
        interrupts.raise_pending()

    def expect(self, specs, processes):
        """
        Take the nodes (NodeSpecs) and processes this run starts: they may publish platoon topics.

        The plant's ``ready_nodes`` must say they are ready before the run starts. ``processes``:
        the launcher's ``{name: Popen}``, read at each check (platoon rejoin's are not in it).
        """
        self.foreign.allow(specs, processes)
        self.ready.expect(specs)

    def watch(self, duration_s=0.05):
        """
        Spin for ``duration_s`` (s) and, once a second, look for foreign nodes.

        :raises RunError: a foreign node has lasted its grace (ForeignWatch.check).
        """
        self.spin(duration_s)
        self.foreign.check(bool(self._started))

    def settle(self):
        """
        At the end of the run.

        Keep watching while a node still looks foreign, until it is known to be the run's or gone
        (or :meth:`watch` raises), so that a run shorter than the grace does not end with a foreign
        node unnoticed.
        """
        self.foreign.check_now()
        self.watch()
        while self.foreign.suspects:
            self.watch(FOREIGN_CHECK_S)

    def probe(self, launcher, plan, timeout_s=CONNECT_TIMEOUT_S):
        """
        Before the start, while the nodes of ``plan`` start.

        Listen for :data:`PROBE_S`, until each of them has said it is ready and until every
        publisher's node is named (the run's own nodes are nameless for a moment as they are
        discovered; for at most NAMELESS_GRACE_S, the rest is :meth:`watch`'s), then say that this
        monitor is ready (the plant waits for it) unless a node the run did not start publishes
        platoon topics.

        :raises ForeignNodes: naming those nodes.
        :raises RunError: a node failed, or not every node was ready within ``timeout_s`` (s,
            wall).
        """
        expected = {spec.fqn for spec in plan if spec.fqn in plan[0].parameters['ready_nodes']}
        earliest, deadline = time.monotonic() + PROBE_S, time.monotonic() + timeout_s
        named_by = None
        while True:
            self.spin(0.05)
            launcher.check_alive()
            now = time.monotonic()
            missing = sorted(fqn for fqn in expected if not self.ready.counts[fqn])
            if not missing and now >= earliest:
                foreign = self.foreign.publishers()
                named_by = named_by or now + NAMELESS_GRACE_S
                if not any(NAMELESS in fqn for fqn in foreign) or now > named_by:
                    break
            if now > deadline:
                raise RunError(
                    f'the graph did not connect within {timeout_s:g} s: not ready: '
                    f'{", ".join(missing)}'
                )
        # A publisher still nameless (a discovery server can tell of endpoints long before their
        # names, with many processes) is left to :meth:`watch`, once the run has started.
        foreign = {fqn: topics for fqn, topics in foreign.items() if NAMELESS not in fqn}
        if foreign:
            raise ForeignNodes(foreign)
        self.ready.announce(self.fqn)

    def wait_for_start(self, launcher, plant, timeout_s=CONNECT_TIMEOUT_S):
        """Wait until the plant announces its start (or has already ended the run)."""
        deadline = time.monotonic() + timeout_s
        while not self._started:
            if launcher.processes[plant].poll() == 0:
                # the run was over before the announcement reached us (e.g. an early collision)
                return
            launcher.check_alive()
            if time.monotonic() > deadline:
                missing = self.ready.not_ready()
                waiting = (
                    f'{len(missing)} of {len(self.ready.expected)} nodes have not said they are '
                    f'ready (their endpoints are not all matched): {", ".join(missing[:10])}'
                    f'{" ..." if len(missing) > 10 else ""}'
                    if missing
                    else 'every node said it is ready; the plant waits for its own endpoints'
                )
                raise RunError(
                    f'the graph did not connect within {timeout_s:g} s: {waiting}; last lines of '
                    f'{plant}:\n{launcher.log_tail(plant)}'
                )
            self.watch()

    def end(self):
        """
        Say on /platoon/run that the run has ended (once).

        The nodes that are still there leave.
        """
        if self._ended:
            return
        self._ended = True
        self._run_pub.publish(self._key_value(key=self.run_id, value=self._ifc.RUN_ENDED))

    def close(self):
        """
        End the run if that was not said yet.

        And leave the domain once the nodes have heard it.
        """
        self.end()
        self._run_pub.wait_for_all_acked(self._rclpy.duration.Duration(seconds=END_ACK_TIMEOUT_S))
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
