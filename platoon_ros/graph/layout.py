"""The layout of a run: how many processes its nodes run in, how long they may take to connect."""
import os
from typing import NamedTuple

from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.monitor import CONNECT_PER_PROCESS_S, CONNECT_TIMEOUT_S
from platoon_ros.graph.plan import container_plans

#: The largest plan (nodes) that runs a process per node by default; a larger one runs in one
#: container per core.
PER_NODE_LIMIT = 28


class Layout(NamedTuple):
    """
    How a run's nodes are placed.

    :param containers: 0: one process per node; N: the plan in N containers.
    :param processes: how many processes the plan runs in.
    :param connect_timeout_s: how long the graph may take to connect (s, wall).
    """

    containers: int
    processes: int
    connect_timeout_s: float


def default_containers(plan_size, cpus=None):
    """
    Return the processes of a plan of ``plan_size`` nodes by default.

    0 (one per node) up to PER_NODE_LIMIT nodes, else one container per core.
    """
    return (
        0 if plan_size <= PER_NODE_LIMIT else max(1, min(cpus or os.cpu_count() or 1, plan_size))
    )


def choose_layout(plan, containers=None):
    """
    Return the :class:`Layout` of ``plan`` in ``containers`` (None: :func:`default_containers`).

    :raises GraphError: naming ``--containers`` if the plan cannot be split so.
    """
    containers = default_containers(len(plan)) if containers is None else containers
    if containers:
        try:
            processes = len(container_plans(plan, containers))
        except ValueError as err:
            raise GraphError(f'--containers {containers}: {err}') from None
    else:
        processes = len(plan)
    return Layout(containers, processes, CONNECT_TIMEOUT_S + CONNECT_PER_PROCESS_S * processes)
