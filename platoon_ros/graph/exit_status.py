"""
The exit statuses of ``platoon run``, ``platoon check`` and the ``platoon`` fixture's errors.

One table (:data:`TABLE`), shown by ``--help`` (:func:`help_epilog`), README and
docs/controller_contract.md (test/cli/test_exit_status.py checks that both carry it), and the
exceptions that carry a status out of a run (:class:`RunFailed`, :class:`ProtocolRefused`; any
other GraphError is bad input, status 2).
"""
from enum import IntEnum
import re
import textwrap

from platoon_ros.graph.errors import GraphError


class ExitStatus(IntEnum):
    """What a ``platoon run`` or ``platoon check`` ended with."""

    OK = 0
    CHECK_FAILED = 1
    BAD_INPUT = 2
    PROTOCOL = 3
    RUN_FAILED = 4
    INVALID = 5
    INTERRUPTED = 130


#: status -> (``platoon run``, ``platoon check``, the fixture's PlatoonRunError).
TABLE = {
    ExitStatus.OK: ('the run ran and its checks passed (a collision is a result, not a failure, '
                    'unless --strict)', 'every rule passed in every scenario', 'no error'),
    ExitStatus.CHECK_FAILED: ('the run ran but a check failed: the bag incomplete, an external '
                              'node that stayed after the end or sent controls after the last '
                              'period, --strict with a collision or a degraded realtime run',
                              'a rule failed in some scenario (a refused control, a failed or '
                              'stalled run among them)', 'status 1: the same checks'),
    ExitStatus.BAD_INPUT: ('bad input: the command line, the scenario, an output path; nothing '
                           'was started', 'bad input: the command line, no command after --',
                           'status 2 (a bad scenario or override)'),
    ExitStatus.PROTOCOL: ("the plant refused a vehicle's control (PROTOCOL: off the grid, ahead "
                          'of its readings, not finite; lockstep)', '-',
                          'status 3'),
    ExitStatus.RUN_FAILED: ('the run failed: a node exited early (the last lines of its log '
                            'shown), the graph did not connect, a lockstep run STALLED, a node '
                            'it did not start took part, the run did not end in time',
                            '-', 'status 4'),
    ExitStatus.INVALID: ('the realtime run is INVALID: it slipped behind its pace (ticks or '
                         'readings late in more than 1 % of the periods), so it measured the '
                         'machine, not the controller; also without --strict', '-',
                         'status 5'),
    ExitStatus.INTERRUPTED: ('Ctrl-C, SIGTERM or SIGHUP (every process stopped)',
                             'Ctrl-C, SIGTERM or SIGHUP (every process stopped)', '-'),
}


class RunFailed(GraphError):
    """A run that could not start or did not end as expected: exit status 4, the reason said."""

    status = ExitStatus.RUN_FAILED

    @staticmethod
    def of(message: str) -> 'RunFailed':
        """Return the error of ``message``: :class:`ProtocolRefused` if it says PROTOCOL."""
        refused = re.search(r'\bPROTOCOL: ', message) is not None
        return (ProtocolRefused if refused else RunFailed)(message)


class ProtocolRefused(RunFailed):
    """The plant refused a vehicle's control (its ``PROTOCOL:`` verdict): exit status 3."""

    status = ExitStatus.PROTOCOL


def status_of(err: Exception) -> int:
    """Return the exit status of an error that ended a command: its ``status``, else 2."""
    return int(getattr(err, 'status', ExitStatus.BAD_INPUT))


def help_epilog(command: str) -> str:
    """Return the table for the ``--help`` of ``command`` (``run`` or ``check``), wrapped."""
    column = {'run': 0, 'check': 1}[command]
    lines = ['exit status (the same table for platoon run, platoon check and the fixture):']
    for status, cells in TABLE.items():
        if cells[column] != '-':
            lines += textwrap.wrap(cells[column], 79, initial_indent=f'  {int(status):>3}  ',
                                   subsequent_indent=' ' * 7)
    return '\n'.join(lines)


def markdown_table() -> str:
    """Return the table as Markdown (README and docs/controller_contract.md carry it)."""
    lines = ['| status | `platoon run` | `platoon check` | the fixture '
             '(`PlatoonRunError.status`) |',
             '|---|---|---|---|']
    for status, cells in TABLE.items():
        lines.append(f'| {int(status)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)
