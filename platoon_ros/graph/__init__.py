"""
The run engine: a scenario through the ROS graph, the library under the ``platoon`` command.

:func:`run` runs one and returns a :class:`RunResult`; a run that cannot start or complete raises
:class:`GraphError`, saying why. The modules: the node plan (plan), the layout, the processes
(launcher), discovery, domain leases (domains), the ROS environment (ros_env), Ctrl-C
(interrupts), the run monitor and its roles (monitor, ready, foreign, clock, diagnostics,
live_view), external vehicles (external), the
run itself (runner, run_dir), a run read back from its bag (recorded, completeness), the replay of
a recorded vehicle (replay) and the comparison study (compare).
"""
import importlib

#: The names of the API, by module: imported on first use, so that importing one module of the
#: package (``platoon_ros.graph.ros_env`` in a node's test, the launch file) loads no more.
_API = {'run': 'api', 'GraphError': 'errors', 'RunResult': 'result'}

__all__ = sorted(_API)


def __getattr__(name):
    if name not in _API:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'{__name__}.{_API[name]}'), name)
