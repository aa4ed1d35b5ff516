"""A stand-in for the graph under ``platoon run`` (cli.run.run_through_graph), for CLI tests."""
from platoon_ros.graph.result import RunResult


def run_through_graph_giving(pace=None, refused=None, calls=None):
    """
    Return a ``run_through_graph`` whose run gives ``pace`` (a PaceVerdict) and ``refused``.

    A collision-free 2 s run that started in 1 s; each call's ``(mode, pace, force_pace)`` is
    appended to ``calls`` if given.
    """
    def run_through_graph(scenario, mode, **options):
        if calls is not None:
            calls.append((mode, options['pace'], options['force_pace']))
        summary = {'scenario': scenario.name, 'duration_s': scenario.duration_s,
                   'collision': False, 'min_gap_m': 5.0}
        return RunResult(summary=summary, traces={}, health=None,
                         timing={'startup_s': 1.0, 'run_wall_s': 2.0, 'resident_mib': {},
                                 'proportional_mib': {}},
                         wall_s=3.0, bag=None, run_dir=None, bag_problems=[],
                         external_problems=[], sim_result=None, pace=pace,
                         refused=refused or {})
    return run_through_graph
