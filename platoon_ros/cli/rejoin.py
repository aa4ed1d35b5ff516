"""
``platoon rejoin RUN_DIR NODE``: restart a node of a running realtime ``platoon run``.

Runs the node in the foreground with the command line and ROS domain ``platoon run`` started it
with (RUN_DIR/commands.json), so with the same parameters and the same run id: the node joins the
running platoon at the current period, and leaves by itself within 2 s of the run's end. Ctrl-C
stops it. NODE is the node's process name in RUN_DIR/logs (``vehicle_3.vehicle``) or its fully
qualified name (``/vehicle_3/vehicle``). README.md, "Faults", shows an example.
"""
import json
import os
from pathlib import Path

from platoon_ros.cli.common import add_subcommand, CliError
from platoon_ros.graph.launcher import COMMANDS_FILE, processes_whose_command
from platoon_ros.graph.ros_env import ros_environment
from platoon_ros.nodes.membership import JOIN_TIMEOUT_S
import yaml


def add_parser(subparsers):
    p = add_subcommand(subparsers, 'rejoin', 'restart a node of a running realtime platoon run',
                       __doc__)
    p.add_argument('run_dir', metavar='RUN_DIR',
                   help="the run's directory (platoon run --run-dir, or the one it printed)")
    p.add_argument('node', metavar='NODE',
                   help='the node: vehicle_3.vehicle or /vehicle_3/vehicle')
    p.set_defaults(run=run)
    return p


def node_command(run_dir, node):
    """
    ``(argv, environment, parameters)`` of ``node`` of the run in ``run_dir``.

    :raises CliError: no commands file, an unknown node, a composed run, a lockstep run, or the
        node is still running.
    """
    path = Path(run_dir) / COMMANDS_FILE
    if not path.is_file():
        raise CliError(f'{run_dir}: no {COMMANDS_FILE}: not the run directory of a platoon run')
    commands = json.loads(path.read_text())
    if commands['composed']:
        raise CliError(
            f'{run_dir}: a composed run: its nodes share one process; rejoin restarts a node of a '
            'run '
            'with one process per node')
    name = node.strip('/').replace('/', '.')
    if name not in commands['nodes']:
        raise CliError(
            f'{run_dir}: no node {node}; expected one of {", ".join(sorted(commands["nodes"]))}')
    argv = commands['nodes'][name]
    params_file, parameters = node_parameters(argv)
    if parameters.get('mode') != 'realtime':
        raise CliError(
            f'{node}: a {parameters.get("mode")} run: only a realtime run goes on without a node '
            'and '
            'takes it back')
    running = processes_whose_command(lambda args: params_file in args)
    if running:
        raise CliError(f'{node} is still running (pid {", ".join(map(str, running))})')
    env = ros_environment(int(commands['domain_id']))
    env.update(
        commands.get('discovery', {})
    )  # a discovery server's client, as the run's nodes are
    return argv, env, parameters


def node_parameters(argv):
    """Return ``(parameter file, its parameters)`` of a node's command line ``argv``."""
    params_file = argv[argv.index('--params-file') + 1]
    return params_file, yaml.safe_load(Path(params_file).read_text())['/**']['ros__parameters']


def run(args):
    argv, env, parameters = node_command(args.run_dir, args.node)
    print(f'rejoining: {" ".join(argv)} (ROS domain {env["ROS_DOMAIN_ID"]})', flush=True)
    print(f'the node waits up to {parameters.get("join_timeout_s", JOIN_TIMEOUT_S):g} s to hear '
          f'run {parameters.get("run_id")} announced; if the run is over, it says so and exits',
          flush=True)
    os.execve(argv[0], argv, env)
