"""
The run monitor's foreign-node watch: nodes this run did not start that publish platoon topics.

Before the start such a node makes the run move to another domain (:class:`ForeignNodes`); while it
runs, one that lasts FOREIGN_GRACE_S (NAMELESS_GRACE_S while its name is unknown) stops it. Except
on the inputs the run's own nodes refuse from it (platoon_ros.nodes.admission: the controls the
plant takes, the links of the built-in followers): there its messages are refused and counted
(the run's summary says how many), so a publisher of those topics only (a ``ros2 topic pub`` on a
vehicle's ``predecessor_control``) neither moves nor stops the run.
"""
from collections import Counter
import os
import re
import time

from platoon_ros.graph.discovery import live_pid16s, participant_process
from platoon_ros.graph.launcher import RunError

#: How often a running run looks for foreign nodes, and how long one must last to stop the run (s,
#: wall).
FOREIGN_CHECK_S = 1.0
FOREIGN_GRACE_S = 3.0
#: How long a publisher whose node name DDS has not resolved yet (rmw's ``_NODE_NAME_UNKNOWN_``:
#: its participant's ROS discovery info is still on its way, seconds on a loaded machine, as with a
#: vehicle restarted by platoon rejoin) may stay unnamed before it stops the run (s, wall).
NAMELESS_GRACE_S = 10.0
#: The node name rmw gives an endpoint whose node is not known yet.
NAMELESS = '_NODE_NAME_UNKNOWN_'


class ForeignNodes(Exception):
    """
    Nodes this run did not start publish platoon topics on its domain before its start.

    :param foreign: ``{fqn: topics}`` (:meth:`ForeignWatch.publishers`).
    """

    def __init__(self, foreign):
        super().__init__(describe(foreign))
        self.foreign = foreign


def describe(foreign):
    """``{fqn: topics}`` of foreign publishers as one phrase."""
    return '; '.join(
        f'node {fqn} publishes {", ".join(topics[:3])}{", ..." if len(topics) > 3 else ""}'
        for fqn, topics in sorted(foreign.items()))


class ForeignWatch:
    """
    Which publishers of platoon topics on the run's domain the run did not start.

    :param node: the run monitor's rclpy node (allowed: it is the run's).
    :param ready: the monitor's :class:`~platoon_ros.graph.ready.ReadyBarrier` (a node restarted
        by platoon rejoin announces itself again: its new instance is allowed).
    """

    def __init__(self, node, ready):
        from platoon_ros.nodes import interfaces as ifc
        self._node, self._ready = node, ready
        self._allowed = Counter({node.get_fully_qualified_name(): 1})
        self._processes = {}  # the launcher's (:meth:`allow`)
        self._admitted = set()  # topics whose nodes refuse foreign publishers (:meth:`allow`)
        self._record = re.compile(ifc.RECORD_REGEX)
        # This host's id in Fast DDS GUIDs, from the node's own publisher (None: another RMW).
        own = next((participant_process(info.endpoint_gid)
                    for info in node.get_publishers_info_by_topic(ifc.RUN)
                    if info.node_name == node.get_name()), None)
        self._host = None if own is None else own[0]
        self.suspects = {}       # fqn -> since when (s, monotonic) it has looked foreign
        self._next_check_s = 0.0

    def allow(self, specs, processes):
        """
        Take the nodes (NodeSpecs) and processes this run starts: they may publish platoon topics.

        ``processes``: the launcher's ``{name: Popen}``, read at each check (platoon rejoin's are
        not in it).
        """
        self._processes = processes
        self._allowed.update(spec.fqn for spec in specs)
        self._admitted = admitted_topics(specs)

    def publishers(self):
        """
        Return ``{fqn: topics}`` of the nodes of platoon topics that this run did not start.

        Those that publish platoon topics (interfaces.RECORD_REGEX; not those of
        :func:`admitted_topics`) in more instances than this run started (or restarted: each
        instance says it is ready for this run). A publisher whose node is not named yet counts
        only if its participant's process on this host (its GUID,
        platoon_ros.graph.discovery.participant_process) is alive and none of this run's
        (:meth:`allow`): a node of this run being discovered is not foreign, nor what Fast DDS
        still knows of a process that has ended (until its participant's lease runs out; it takes
        no part). One on another host counts after its grace, as before it is named.
        """
        instances = {}
        alive = own = None  # low 16 bits of pids, read once a call when a publisher is nameless
        for topic, _ in self._node.get_topic_names_and_types():
            if not self._record.fullmatch(topic) or topic in self._admitted:
                continue
            names = []
            for info in self._node.get_publishers_info_by_topic(topic):
                process = participant_process(info.endpoint_gid)
                if info.node_name == NAMELESS and process is not None and process[0] == self._host:
                    if alive is None:
                        alive = live_pid16s()
                        own = {pid & 0xFFFF for pid in [os.getpid(), *(
                            proc.pid for proc in self._processes.values())]}
                    if process[1] not in alive or process[1] in own:
                        continue
                names.append(f"{info.node_namespace.rstrip('/')}/{info.node_name}")
            for fqn, count in Counter(names).items():
                if count > max(self._allowed[fqn], self._ready.counts[fqn]):
                    instances.setdefault(fqn, []).append(topic)
        return instances

    def check(self, started):
        """
        Once every FOREIGN_CHECK_S, look for foreign nodes (``started``: the run has started).

        Raise :class:`RunError` naming one that has published platoon topics for FOREIGN_GRACE_S,
        or NAMELESS_GRACE_S while its name is unknown (it is being discovered; a restarted node's
        old instance also outlives it until its DDS lease ends).
        """
        now = time.monotonic()
        if now < self._next_check_s:
            return
        self._next_check_s = now + FOREIGN_CHECK_S
        foreign = self.publishers()
        if not started:
            # While the graph starts, a discovery server tells the monitor of endpoints seconds
            # before their nodes' names arrive (ros_discovery_info; 40 processes and more on a
            # loaded machine): a nameless publisher is a suspect once the run has started.
            foreign = {fqn: topics for fqn, topics in foreign.items() if NAMELESS not in fqn}
        self.suspects = {fqn: self.suspects.get(fqn, now) for fqn in foreign}
        lasting = {
            fqn: topics
            for fqn, topics in foreign.items() if now -
            self.suspects[fqn] >= (NAMELESS_GRACE_S if NAMELESS in fqn else FOREIGN_GRACE_S)
        }
        if lasting:
            raise RunError(
                f'{describe(lasting)}: this run did not start it; stopping the run (a node left '
                'over '
                f'from another run, or restarted without platoon rejoin?)')

    def check_now(self):
        """Make the next :meth:`check` look, whenever it comes."""
        self._next_check_s = 0.0


def admitted_topics(specs):
    """
    Return the topics of the plan (NodeSpecs) whose subscribers refuse publishers outside the run.

    Each vehicle's ``control`` (the plant's input) and the links of each vehicle the run starts
    (platoon_ros.nodes.vehicle.LINK_TOPICS; an external vehicle's node is not platoon_ros's).
    """
    from platoon_ros.nodes import interfaces as ifc
    from platoon_ros.nodes.vehicle import LINK_TOPICS
    vehicles = [spec for spec in specs if spec.executable == 'vehicle']
    return ({f'{spec.namespace}/{ifc.CONTROL}' for spec in vehicles}
            | {f'{spec.namespace}/{topic}' for spec in vehicles if not spec.external
               for topic in LINK_TOPICS.values()})
