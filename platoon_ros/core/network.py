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
the scenario's ``follower.detector`` is on.
"""
import numpy as np

from platoon_ros.core.attack import attack_seed, Tamper
from platoon_ros.core.controller import FollowerGains
from platoon_ros.core.delay import link_seed
from platoon_ros.core.follower import Follower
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
        gamma, drag = sc.model.gamma, sc.model.drag
        self.models = [VehicleModel(float(gamma[k]), float(drag[k])) for k in range(sc.n_vehicles)]
        self.followers = []
        for k in range(1, sc.n_vehicles):
            follower = Follower(
                self.models[k],
                FollowerGains(float(sc.gains.beta[k - 1]), sc.gains.sigma,
                              sc.gains.potential_c), sc.terms, sc.delay_periods,
                sc.control_period_s, sc.history, sc.hold_limit_s, sc.fallback_margin_m,
                detector=sc.options if sc.options.detector else None)
            follower.predecessor = self.models[k - 1]
            self.followers.append(follower)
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
        return u, u_local, z, z_v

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


def link_tamper(scenario, k):
    """Return the :class:`~platoon_ros.core.attack.Tamper` of follower k's link, None if none."""
    attacks = [a for a in scenario.attacks if a.link == k]
    return Tamper(attacks, attack_seed(link_seed(scenario.seed, k))) if attacks else None


def forged_pair(tamper):
    """Return the link's ``forge`` of an offline payload ``(period, u)``: its value forged."""
    def forge(stamp_ns, payload):
        return payload[0], tamper.value(stamp_ns, payload[1])
    return forge
