"""The result of a run through the graph: :class:`RunResult`, from the plant's ground truth."""
from pathlib import Path
from typing import NamedTuple, Optional

from platoon_ros.core.health import RunHealth
from platoon_ros.core.pacing import PaceVerdict
from platoon_ros.core.simulator import result_from_truth, SimResult


class RunResult(NamedTuple):
    """
    What :func:`platoon_ros.graph.run` returns.

    :param summary: the run's summary, as ``platoon sim`` computes it (core.metrics.summary): what
        ``platoon run --json`` writes, without its ``wall_time_s``, ``timing`` and ``health``.
    :param traces: per-period numpy arrays (core.simulator.SimResult.SERIES): ``t`` (s); ``y``
        (m), ``v`` (m/s), ``u`` (m/s^2) of every vehicle, leader first; ``gaps_m``,
        ``rel_speeds_mps``, ``z_reg``, ``zv_reg``, ``u_local`` per follower.
    :param health: a realtime run's health (core.health.RunHealth); None in lockstep.
    :param timing: ``startup_s`` (launch to period 0, s), ``run_wall_s`` (period 0 to the end,
        s), ``resident_mib`` and ``proportional_mib`` (each process's peak memory, MiB),
        ``processes`` and ``discovery``; realtime: ``tick_wall_s`` (period 0 to the last period,
        s).
    :param wall_s: the run's wall time, launch to end (s).
    :param bag: the recorded bag's directory, or None (not recorded).
    :param run_dir: the run directory (logs, parameter files, the plant's record), or None (a
        temporary one, removed).
    :param bag_problems: what the bag lacks, one line per topic (graph.completeness), and why a
        lockstep bag gives no residual trace (below); empty if whole or not recorded.
    :param external_problems: where an external node broke the contract at the run's end.
    :param sim_result: the ground truth as a core.simulator.SimResult (for the plots); with the
        own-sensor check on (``follower.detector``), its ``extra['detections']`` lists each
        follower's detections as the offline simulator does, from their /diagnostics statuses
        (platoon_ros.graph.diagnostics.detections_of), and a lockstep run recorded into a bag
        its ``extra['residuals']``, the check's residual and threshold of every period replayed
        from the bag (platoon_ros.graph.recorded.replayed_residuals), as the offline simulator
        gives them.
    :param refused: the messages each node refused from publishers outside the run's plan,
        ``{status name: count}`` of those that refused any (graph.diagnostics.refused_messages).
    :param pace: a realtime run's pace verdict (core.pacing.PaceVerdict: its pace, whether it
        slipped and is INVALID, the pace that would have held); None in lockstep.
    """

    summary: dict
    traces: dict
    health: Optional[RunHealth]
    timing: dict
    wall_s: float
    bag: Optional[Path]
    run_dir: Optional[Path]
    bag_problems: list
    external_problems: list
    sim_result: SimResult
    pace: Optional[PaceVerdict]
    refused: dict


def truth_result(scenario, truth, mode):
    """
    Return the SimResult of a graph run's ground truth.

    The ground truth is platoon_ros.graph.recorded.GroundTruth (y, v and the commanded u of every
    period): :func:`~platoon_ros.core.simulator.result_from_truth`, as ``platoon sim`` and
    ``platoon report`` compute theirs.
    """
    return result_from_truth(scenario, truth.t, truth.y, truth.v, truth.u, mode=f'graph-{mode}')
