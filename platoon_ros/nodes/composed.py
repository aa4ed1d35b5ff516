"""
composed: every node of a node plan in one process and one executor (``platoon run --composed``).

For large platoons: one process instead of one per node, the same node classes, names, namespaces,
parameters and remappings as the separate processes. The plan comes as the JSON file that
``platoon run`` writes (a list of NodeSpec fields); the run ends when the plant ends it.
"""
import json
import sys

from platoon_ros.nodes.delay_relay import DelayRelay
from platoon_ros.nodes.parameters import ParameterError
from platoon_ros.nodes.plant import PlantNode
from platoon_ros.nodes.spin import parse_node_args, run_nodes
from platoon_ros.nodes.vehicle import VehicleNode
import rclpy
from rclpy.parameter import Parameter

NODE_CLASSES = {'plant': PlantNode, 'vehicle': VehicleNode, 'delay_relay': DelayRelay}


def build_nodes(plan, nodes=None):
    """
    Instantiate the plan's nodes (dicts with executable, name, namespace, parameters, remappings).

    Appending each to ``nodes`` as soon as it exists so that a failure half-way can clean up.
    """
    nodes = [] if nodes is None else nodes
    for spec in plan:
        cli_args = ['--ros-args', '-r', f"__node:={spec['name']}"]
        for source, target in spec['remappings']:
            cli_args += ['-r', f'{source}:={target}']
        overrides = [Parameter(name, value=value) for name, value in spec['parameters'].items()]
        nodes.append(NODE_CLASSES[spec['executable']](namespace=spec['namespace'],
                                                      cli_args=cli_args,
                                                      parameter_overrides=overrides))
    return nodes


def main(args=None):
    """
    Run every node of the plan in this process until the plant ends the run.

    SIGINT or SIGTERM.
    """
    argv = list(sys.argv if args is None else args)
    usage = __doc__ + '\nUsage: composed PLAN.json [--ros-args ...]'
    if len(argv) < 2 or argv[1].startswith('-'):
        parse_node_args(usage, argv)  # prints the usage for --help
        print('composed: expected the plan file (JSON) as the first argument', file=sys.stderr)
        sys.exit(2)
    parse_node_args(usage, argv[:1] + argv[2:])
    with open(argv[1]) as f:
        plan = json.load(f)
    rclpy.init(args=argv)
    sys.exit(run_nodes(lambda nodes: build_nodes(plan, nodes), bad_input=ParameterError))


if __name__ == '__main__':
    main()
