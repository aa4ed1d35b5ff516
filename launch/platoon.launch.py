"""
Launch a scenario as the platoon graph.

``ros2 launch platoon_ros platoon.launch.py scenario:=paper_delay``.

The same node plan as ``platoon run`` (platoon_ros.graph.plan): the plant, a vehicle per vehicle
and a delay relay per link, with the same names, namespaces, parameters and remappings. Arguments:
``scenario`` (a name under config/scenarios or a YAML path), ``mode`` (lockstep or realtime),
``duration`` (s, empty for the scenario's), ``output_path`` (a new bag directory for the plant's
record of the run, empty for none).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from platoon_ros.graph.plan import node_plan
from platoon_ros.graph.scenarios import load


def _plan_nodes(context):
    duration = LaunchConfiguration('duration').perform(context)
    scenario = load(
        LaunchConfiguration('scenario').perform(context),
        float(duration) if duration else None)
    plan = node_plan(scenario, LaunchConfiguration('mode').perform(context),
                     output_path=LaunchConfiguration('output_path').perform(context))
    return [
        Node(package='platoon_ros', executable=spec.executable, name=spec.name,
             namespace=spec.namespace, parameters=[spec.parameters], remappings=spec.remappings,
             output='screen') for spec in plan
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='paper_delay',
                              description='scenario name or YAML file'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description='lockstep or realtime'),
        DeclareLaunchArgument('duration', default_value='',
                              description='override the duration (s)'),
        DeclareLaunchArgument('output_path', default_value='',
                              description="new bag directory for the plant's record of the run"),
        OpaqueFunction(function=_plan_nodes),
    ])
