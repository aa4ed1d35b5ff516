"""
The run engine: a scenario through the ROS graph, the library under the ``platoon`` command.

:func:`run` runs one and returns a :class:`RunResult`; a run that cannot start or complete raises
:class:`GraphError`, saying why. The modules: the node plan (plan), the layout, the processes
(launcher), discovery, domain leases and the ROS environment (ros_env), the run monitor and its
roles (monitor, ready, foreign, clock, diagnostics, live_view), external vehicles (external), the
run itself (runner, run_dir), a run read back from its bag (recorded, completeness), the replay of
a recorded vehicle (replay) and the comparison study (compare).
"""
from platoon_ros.graph.api import run
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.result import RunResult

__all__ = ['GraphError', 'run', 'RunResult']
