"""
The string's radio links offline, as the lockstep graph has them.

The oracle for runs whose links can lose a control or deliver it later than theta.

Each follower k runs the core :class:`~platoon_ros.core.follower.Follower` (what its vehicle node
runs, so the degraded modes are the same), fed with the predecessor's controls through a
:class:`~platoon_ros.core.delay.LinkModel` seeded as the run's relay k
(:func:`~platoon_ros.core.delay.link_seed`) and run by the relay's own rule, a
:class:`~platoon_ros.core.link.LockstepLink`; in the graph its watermarks make the follower decide
at period n with exactly the controls released by then. Here period n therefore computes the
string leader first; link k gets the tick of period n, then vehicle k-1's control of period n,
and follower k gets every control the link releases in these two steps before it computes its own.

The arithmetic per follower is the vehicle node's, so a lockstep graph run publishes the same
controls bit for bit. The scenario's attacks (platoon_ros.core.attack) forge the values inside each
link, with the relay's rule (:func:`forged_pair`), and each follower runs the own-sensor check when
the scenario's ``follower.detector`` is on; its verdict of every period is kept
(:meth:`LinkedString.residuals`).

:func:`replay_follower` runs one follower's law again over the inputs a lockstep graph run
recorded, in the order its vehicle node takes them: the same controls and the same check, period
by period.
"""
import numpy as np
from platoon_ros.core.attack import attack_seed, Tamper
from platoon_ros.core.controller import FollowerGains
from platoon_ros.core.delay import link_seed
from platoon_ros.core.detector import ResidualLog
from platoon_ros.core.follower import Follower
from platoon_ros.core.inputs import PeriodInputs
from platoon_ros.core.lane import predecessor_at, predecessor_schedules
from platoon_ros.core.link import LockstepLink
from platoon_ros.core.vehicle_model import VehicleModel


class LinkedString:
    """
    The followers of a paper-law scenario, each behind its emulated link.

    One period at a time.
    """

    def __init__(self, scenario):
        if scenario.controller.law != 'paper':
            raise ValueError(
                f'{scenario.name}: controller.law: links that lose or delay controls beyond theta '
                f"are emulated offline for the paper's law only, got {scenario.controller.law!r}")
        sc = scenario
        self.period_ns = int(round(sc.control_period_s * 1e9))
        self.models = vehicle_models(sc)
        self.followers = []
        for k in range(1, sc.n_vehicles):
            follower = follower_of(sc, k)
            follower.predecessor = self.models[k - 1]
            self.followers.append(follower)
        self._log = ResidualLog(len(self.followers)) if sc.options.detector else None
        theta_ns = int(round(sc.theta_s * 1e9))
        self.tampers = [link_tamper(sc, k) for k in range(1, sc.n_vehicles)]
        self.links = [LockstepLink(sc.links, link_seed(sc.seed, k), self.period_ns, theta_ns,
                                   None if tamper is None else forged_pair(tamper))
                      for k, tamper in zip(range(1, sc.n_vehicles), self.tampers)]

    def controls(self, n, u_leader, gaps, rel, speeds, lane=None):
        """
        Return the controls of period n (leader first) and the followers' ``(u_local, z, z_v)``.

        From the period's readings (gaps and relative speeds of followers 1..n, speeds of every
        vehicle).

        With a :class:`~platoon_ros.core.lane.Lane` the followers compute in lane order, each fed
        by its lane predecessor; a vehicle outside the lane gets control 0 and NaN for the rest.
        """
        count = len(self.followers)
        u = np.zeros(count + 1)
        u_local, z, z_v = np.full(count, np.nan), np.full(count, np.nan), np.full(count, np.nan)
        u[0] = u_leader
        order = range(count + 1) if lane is None else lane.order
        for ahead, k in zip(order[:-1], order[1:]):
            i = k - 1  # follower k's link and law
            self._send(i, n, u[ahead])
            u[k], u_local[i], z[i], z_v[i] = self.followers[i].control(
                n, gaps[i], rel[i], speeds[k])[:4]
        if self._log is not None:
            computed = set(order[1:])
            self._log.add(f.detector.verdict if k in computed else None
                          for k, f in enumerate(self.followers, start=1))
        return u, u_local, z, z_v

    def residuals(self):
        """
        Return the own-sensor check's residual and threshold of every period computed so far.

        A :class:`~platoon_ros.core.detector.Residuals` (periods x followers), None with the check
        off.
        """
        return None if self._log is None else self._log.residuals()

    def retarget(self, n, k, predecessor, reason=None):
        """
        Follower k follows vehicle ``predecessor`` from period n on.

        Its link drops what is in flight (the old predecessor's controls, which a vehicle node
        rejects as stale) and its law restarts (``Follower.retarget``).
        """
        self.links[k - 1].drop_held()
        self.followers[k - 1].retarget(n, self.models[predecessor], reason)

    def _send(self, i, n, u):
        """
        Tick n, then vehicle i's control of period n, into link i + 1.

        Follower i + 1 gets what the link releases (its watermarks are what the graph needs to know
        this; here they go unused).
        """
        link, follower, tick_ns = self.links[i], self.followers[i], n * self.period_ns
        for released in (link.on_tick(tick_ns).released, link.on_input(tick_ns, (n, u)).released):
            for stamp_period, value in released:
                follower.add_predecessor_control(stamp_period, value)

    def detections(self):
        """Per follower, its own-sensor check's detections ``(period, residual, threshold)``."""
        return [list(f.detections) for f in self.followers]

    def sources(self):
        """
        Count, per follower, the periods that used each source of ``u_{k-1}``.

        Per follower, how many periods used each source of ``u_{k-1}`` (received, history, held,
        autonomous) and the rejected controls (duplicate, stale, ...).
        """
        return [dict(f.counts) for f in self.followers]


def vehicle_models(scenario):
    """Return the VehicleModel of every vehicle of ``scenario``, leader first."""
    gamma, drag = scenario.model.gamma, scenario.model.drag
    return [VehicleModel(float(gamma[k]), float(drag[k])) for k in range(scenario.n_vehicles)]


def follower_of(scenario, k):
    """Return follower k's :class:`~platoon_ros.core.follower.Follower` of ``scenario``."""
    sc = scenario
    return Follower(vehicle_models(sc)[k],
                    FollowerGains(float(sc.gains.beta[k - 1]), sc.gains.sigma,
                                  sc.gains.potential_c), sc.terms, sc.delay_periods,
                    sc.control_period_s, sc.history, sc.hold_limit_s, sc.fallback_margin_m,
                    detector=sc.options if sc.options.detector else None)


class Replayed:
    """
    What :func:`replay_follower` computes, per period 0, 1, ... of the run.

    :param u: the control (m/s^2); NaN where the follower did not compute one.
    :param residual_mps2: its own-sensor check's residual (m/s^2; NaN: did not decide).
    :param threshold_mps2: the check's threshold (m/s^2), NaN as the residual.
    :param detections: ``[(period, residual m/s^2, threshold m/s^2)]``, as
        :attr:`Follower.detections <platoon_ros.core.follower.Follower.detections>`.
    """

    def __init__(self, rows):
        self.u = np.full(rows, np.nan)
        self.residual_mps2 = np.full(rows, np.nan)
        self.threshold_mps2 = np.full(rows, np.nan)
        self.detections = []


def replay_follower(scenario, k, rows, readings, link):
    """
    Run follower k's law again over the inputs a *lockstep* graph run recorded.

    The vehicle node's order (platoon_ros.nodes.vehicle): period n is computed once its readings
    are in and either the predecessor control it needs is in or the relay's watermark stamped t_n
    or later says it will not come. In lockstep that is deterministic: the relay publishes a
    control before the watermark that follows its release (platoon_ros.core.link), and a control
    released after that watermark is released at a later tick, which the plant gives only once
    period n's control is in. So feeding the link's messages in their recorded order up to that
    point gives the law exactly the controls it had at period n, and the replay computes what the
    node computed (:func:`replay_follower`'s caller checks it against the recorded controls).
    In realtime the follower's wait ends on the wall clock, which the bag does not hold: a replay
    of a realtime run is not exact, and the caller does not make one.

    :param scenario: the run's Scenario.
    :param k: the follower (1..n).
    :param rows: periods of the run (its ground truth's rows): 0..rows - 1 are replayed.
    :param readings: ``{period: [(key, value), ...]}``, each period's readings (``gap`` m,
        ``rate`` m/s, ``speed`` m/s) in recorded order.
    :param link: ``[(stamp period or None off the grid, value m/s^2, watermark)]``, the messages
        of the follower's predecessor_control in recorded order (``watermark``: a relay watermark,
        its value unused).
    :return: a :class:`Replayed`; the replay stops at the first period whose readings are not all
        in, or when the follower leaves the lane.
    """
    follower = follower_of(scenario, k)
    models = vehicle_models(scenario)
    schedule = predecessor_schedules(scenario.n_vehicles, scenario.outside, scenario.events)[k]
    inputs = PeriodInputs(1, Follower.READINGS)
    inputs.start(0)
    out = Replayed(rows)
    following, position, watermark = None, 0, -1
    for n in range(rows):
        ahead = predecessor_at(schedule, n)
        if ahead < 0:
            if following is None:
                inputs.skip_to(n + 1)  # outside the lane from the start: not merged yet
                continue
            break  # it left the lane
        if ahead != following:
            if following is None and n == 0:
                follower.predecessor = models[ahead]
            else:
                follower.retarget(n, models[ahead])
            following = ahead
        for key, value in readings.get(n, ()):
            inputs.offer(n, key, value)
        if not inputs.complete(n):
            break
        while position < len(link) and not (follower.has_predecessor_control(n)
                                            or watermark >= n):
            stamp_period, value, is_watermark = link[position]
            position += 1
            if is_watermark:
                watermark = max(watermark, -1 if stamp_period is None else stamp_period)
            else:
                follower.add_predecessor_control(stamp_period, value)
        values = inputs.take(n)
        out.u[n] = follower.control(n, *[values[key] for key in Follower.READINGS]).u
        verdict = follower.detector.verdict if follower.detector is not None else None
        if verdict is not None:
            out.residual_mps2[n], out.threshold_mps2[n] = verdict.residual_mps2, \
                verdict.threshold_mps2
    out.detections = list(follower.detections)
    return out


def link_tamper(scenario, k):
    """Return the :class:`~platoon_ros.core.attack.Tamper` of follower k's link, None if none."""
    attacks = [a for a in scenario.attacks if a.link == k]
    return Tamper(attacks, attack_seed(link_seed(scenario.seed, k))) if attacks else None


def forged_pair(tamper):
    """Return the link's ``forge`` of an offline payload ``(period, u)``: its value forged."""
    def forge(stamp_ns, payload):
        return payload[0], tamper.value(stamp_ns, payload[1])
    return forge
