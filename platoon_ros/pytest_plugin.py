"""
The ``platoon`` pytest fixture: integration tests of your controller in a platoon run.

Installed with the package (entry point ``pytest11``), so a test in any repository can write::

    def test_my_cacc(platoon):
        run = platoon.run('paper_delay', external={3: ['ros2', 'run', 'my_pkg', 'cacc']},
                          delay_s=0.3, duration_s=5.0)
        assert not run.summary['collision']
        assert run.traces['gaps_m'][:, 2].min() > 1.0

:meth:`Platoon.run` runs a scenario through the ROS graph (:func:`platoon_ros.graph.run`, what
``platoon run`` calls: lockstep or realtime, recorded into a bag) with chosen followers external
(your node's command, started with the run's ``--ros-args``; docs/controller_contract.md) or given
another built-in law, and the scenario's link faults overridden. It returns a :class:`PlatoonRun`:
the summary of ``platoon run``, the per-period traces as numpy arrays, the bag's path and the run
directory. A run that fails (your node never ready, a lockstep run stalled, a refused control)
raises :class:`PlatoonRunError` with the reason. Every process a run starts is stopped before it
returns.
"""
from pathlib import Path
from typing import NamedTuple

import pytest
import yaml

#: How long a run waits for its external nodes to be ready, by default (s, wall).
EXTERNAL_TIMEOUT_S = 60.0


class PlatoonRunError(AssertionError):
    """
    A platoon run that did not complete; the message says why.

    :attr:`status` is the exit status ``platoon run`` would have given (the table of
    platoon_ros.graph.exit_status: 1 a check failed, 2 bad input, 3 a refused control, 4 the run
    failed, 5 a realtime run that slipped, INVALID).
    """

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


class PlatoonRun(NamedTuple):
    """
    The outcome of :meth:`Platoon.run`.

    :param summary: the summary ``platoon run --json`` writes (core.metrics.summary).
    :param traces: per-period numpy arrays: ``t`` (s); ``y`` (m), ``v`` (m/s), ``u`` (m/s^2) of
        every vehicle, leader first; ``gaps_m``, ``rel_speeds_mps``, ``z_reg``, ``zv_reg``,
        ``u_local`` per follower (core.simulator.SimResult).
    :param bag: the run's bag (rosbag2 MCAP directory).
    :param run_dir: its logs, parameter files and the plant's record.
    """

    summary: dict
    traces: dict
    bag: Path
    run_dir: Path


class Platoon:
    """Runs platoon scenarios for a test, each in a directory of its own under ``root``."""

    def __init__(self, root):
        self.root = Path(root)
        self._runs = 0

    def run(self, scenario, external=None, laws=None, delay_s=None, links=None,
            mode='lockstep', duration_s=None, theta_s=None, composed=False,
            external_timeout_s=EXTERNAL_TIMEOUT_S, pace='auto'):
        """
        Run ``scenario`` through the ROS graph and return a :class:`PlatoonRun`.

        :param scenario: a scenario name (config/scenarios) or YAML file.
        :param external: follower index -> the command (a list) that starts its node.
        :param laws: follower index -> a built-in law (``paper``, ``acc``, ``ploeg``) instead of
            the scenario's.
        :param delay_s: every link's delay (s; the scenario's ``links.delay_s``).
        :param links: fields of the scenario's ``links`` section to override (docs/scenarios.md).
        :param mode: ``lockstep`` or ``realtime``.
        :param duration_s: the run's length (s); default the scenario's.
        :param theta_s: the delay the laws compensate (s); default the scenario's.
        :param composed: run the built-in nodes in one process (faster to start).
        :param external_timeout_s: how long to wait for the external nodes to be ready (s).
        :param pace: realtime: simulated seconds per wall second, 0 < pace <= 1, run as given; or
            ``auto``: the pace ``platoon run --pace auto`` measures for this run's plan
            (platoon_ros.graph.pace).
        :raises PlatoonRunError: the run did not complete, an external node broke the contract at
            its end, or a realtime run slipped (INVALID: it measured the machine, not the
            controller).
        """
        # Imported here, so that loading the plugin costs a test session nothing.
        from platoon_ros import graph
        from platoon_ros.graph.exit_status import ExitStatus, status_of
        from platoon_ros.core.scenario import read_raw, scenario_from_dict
        from platoon_ros.graph.external import External
        from platoon_ros.graph.scenarios import resolve_scenario
        path = resolve_scenario(scenario)
        raw = read_raw(path)
        raw.pop('extends', None)
        raw['links'] = {**(raw.get('links') or {}), **(links or {})}
        if delay_s is not None:
            raw['links']['delay_s'] = float(delay_s)
        for field, value in (('duration_s', duration_s), ('theta_s', theta_s)):
            if value is not None:
                raw[field] = float(value)
        sc = scenario_from_dict(raw, source=path.name)
        self._runs += 1
        run_dir = self.root / f'{self._runs:02d}_{sc.name}'
        bag = run_dir / 'bag'
        runner = External(external or {}, external_timeout_s, laws=laws)
        try:
            result = graph.run(sc, mode, layout='composed' if composed else None, record=bag,
                               external=runner, run_dir=run_dir,
                               scenario_text=yaml.safe_dump(raw, sort_keys=False),
                               pace=pace if mode == 'realtime' else 'auto',
                               force_pace=mode == 'realtime' and pace != 'auto')
        except graph.GraphError as err:
            raise PlatoonRunError(f'{sc.name}: {err}', status_of(err)) from None
        if result.external_problems:
            raise PlatoonRunError(f'{sc.name}: ' + '; '.join(result.external_problems),
                                  ExitStatus.CHECK_FAILED)
        if result.pace is not None and result.pace.invalid:
            raise PlatoonRunError(f'{sc.name}: {result.pace.line()}', ExitStatus.INVALID)
        return PlatoonRun(result.summary, result.traces, bag, run_dir)


@pytest.fixture
def platoon(tmp_path):
    """Provide a :class:`Platoon` whose runs go under the test's ``tmp_path``."""
    return Platoon(tmp_path / 'platoon')
