"""
``platoon``: the project's command.

Simulate offline, compare controllers, study attacks on the links, run through the ROS graph,
check a vehicle node of yours against the contract, restart a node of a running run, tune, record
bags, play them back, replay a recorded controller, report on a recorded run.
``platoon COMMAND --help`` tells more about each command.
"""
import argparse
import os
import sys

# Only the standard library at import: the console script imports this module before main() runs,
# and a Ctrl-C during the imports of numpy and rclpy is then an interruption like any other.


def build_parser():
    """Return the ``platoon`` argument parser, one subparser per command."""
    from platoon_ros.cli import (attack, check, compare, play, record, rejoin, replay, report, run,
                                 sim, tune)
    from platoon_ros.help_text import plain
    parser = argparse.ArgumentParser(prog='platoon', description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    subparsers = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for module in (sim, compare, attack, run, check, rejoin, tune, record, play, replay, report):
        module.add_parser(subparsers)
    return parser


def main(argv=None):
    """Entry point: returns the exit status (platoon_ros.graph.exit_status.TABLE)."""
    try:
        from platoon_ros.graph import interrupts
        interrupts.install()  # a Ctrl-C in a finalizer is not lost
        status = _run(argv)
    except KeyboardInterrupt:
        print('platoon: interrupted', file=sys.stderr)
        status = 130
    except BrokenPipeError:  # stdout closed early (``platoon report BAG | head``): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    from platoon_ros.nodes.shutdown import exit_status
    return exit_status(status)  # os._exit after a teardown left behind (a DDS deadlock)


def _run(argv):
    from platoon_ros.bag.errors import BagError
    from platoon_ros.cli.common import CliError
    from platoon_ros.core.scenario import ScenarioError
    from platoon_ros.graph.errors import GraphError
    from platoon_ros.graph.exit_status import status_of
    args, unknown = build_parser().parse_known_args(argv)
    if unknown:  # the command's own usage, not platoon's
        args.parser.error(f'unrecognized arguments: {" ".join(unknown)}')
    try:
        return args.run(args)
    except (CliError, GraphError, ScenarioError, BagError) as err:
        print(f'platoon: error: {err}', file=sys.stderr)
        return status_of(err)  # the table of platoon_ros.graph.exit_status


if __name__ == '__main__':
    sys.exit(main())
