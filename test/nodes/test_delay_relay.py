"""
platoon_ros.nodes.delay_relay over real DDS.

Timing in realtime, tick release in lockstep, loss, link faults, diagnostics, parameter errors,
signals.

The relay runs as a child process on the test's ROS domain, namespaced and remapped as the
launcher does for link 0 -> 1; the test process plays vehicle 0 (publishes controls), vehicle 1
(receives them) and, in lockstep, the plant (publishes /clock).
"""
import itertools
import math
import os
import shutil
import signal
import sys
from test.machine import scaled
from test.procs import wait_until
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped
import numpy as np
from platoon_ros.core.delay import LinkConfig, LinkModel
from platoon_ros.nodes import interfaces
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

INPUT_TOPIC = '/vehicle_0/control'
OUTPUT_TOPIC = '/vehicle_1/predecessor_control'
STATUS_NAME = 'platoon/link_0_1'
DISCOVERY_TIMEOUT_S = 15.0  # a child starting and being discovered, on a busy 2-core machine
EXIT_BUDGET_S = 2.0  # the relay must be gone this long after SIGINT or SIGTERM
TIMING_TOLERANCE_S = 0.002  # realtime: median of achieved minus asked delay
#: Realtime: bound on rare OS scheduling outliers of a shared 2-core machine (s).
OUTLIER_TOLERANCE_S = 0.02
PERIOD_NS = 10_000_000  # lockstep: sim time between /clock ticks


def _may_use_sched_fifo(priority):
    """
    Return whether this process may put a thread under SCHED_FIFO at ``priority``.

    Whether this process may put a thread under SCHED_FIFO at ``priority`` (tried on a short-lived
    thread, whose policy dies with it).
    """
    permitted = []

    def probe():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            permitted.append(True)
        except OSError:
            permitted.append(False)
    thread = threading.Thread(target=probe)
    thread.start()
    thread.join()
    return permitted[0]


#: SCHED_FIFO priority of the relay process in the timing tests (``chrt -f``), where permitted:
#: on a 2-core machine loaded by other processes, normal scheduling misses the 2 ms p99 (see the
#: relay's module docstring). 0: normal scheduling.
REALTIME_PRIORITY = 10 if shutil.which('chrt') and _may_use_sched_fifo(10) else 0

LINK_PARAMETERS = ('delay_model', 'delay_s', 'jitter_s', 'min_delay_s', 'max_delay_s',
                   'loss_probability', 'ge_p_good_to_bad', 'ge_p_bad_to_good', 'ge_loss_good',
                   'ge_loss_bad', 'spike_probability', 'spike_delay_s', 'reorder_probability',
                   'reorder_delay_s', 'duplicate_probability', 'duplicate_delay_s', 'outages_s')


def start_relay(process_group, name='relay', priority=0, **parameters):
    """
    Start the relay for link 0 -> 1 with the given ROS parameters.

    Under ``chrt -f priority`` if ``priority`` > 0.
    """
    ros_params = [arg for key, value in parameters.items() for arg in ('-p', f'{key}:={value}')]
    prefix = ['chrt', '-f', str(priority)] if priority > 0 else []
    return process_group.start(name, [
        *prefix, sys.executable, '-m', 'platoon_ros.nodes.delay_relay', '--ros-args',
        '-r', '__ns:=/vehicle_1', '-r', f'input:={INPUT_TOPIC}', '-r', f'output:={OUTPUT_TOPIC}',
        *ros_params])


def predicted_fates(seed, period_ns=PERIOD_NS, **parameters):
    """
    Return the fates the relay will draw, from the same core model.

    For messages sent every ``period_ns`` of link time: an iterator over Fate. ``outages_s`` is the
    parameter, flat.
    """
    config = {key: value for key, value in parameters.items() if key in LINK_PARAMETERS}
    outages = config.pop('outages_s', [])
    config = LinkConfig(**config, outages_s=tuple(zip(outages[::2], outages[1::2])))
    model = LinkModel(config, seed)
    for n in itertools.count():
        yield model.draw(n * period_ns / 1e9)  # as the relay computes link time


def cpu_seconds(pid):
    """User plus system CPU time (s) a process has used so far."""
    with open(f'/proc/{pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class LinkEnds:
    """
    The relay's neighbours in the test process: vehicle 0, vehicle 1 and the plant's /clock.

    Records the stamps of the controls it publishes, every relayed control as ``(stamp_ns,
    accel.linear.x, receive wall time ns, tick index)``, every watermark apart, where the tick
    index is the number of /clock ticks published before it arrived minus one, and the latest
    ``platoon/link_0_1`` status as a dict.
    """

    def __init__(self, context) -> None:
        self.node = Node('link_ends', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.controls = self.node.create_publisher(AccelStamped, INPUT_TOPIC,
                                                   interfaces.PERIODIC_QOS)
        self.clock = self.node.create_publisher(Clock, interfaces.CLOCK, interfaces.CLOCK_QOS)
        self.output = self.node.create_subscription(
            AccelStamped, OUTPUT_TOPIC, self._on_output, interfaces.PERIODIC_QOS)
        self.diagnostics = self.node.create_subscription(DiagnosticArray, interfaces.DIAGNOSTICS,
                                                         self._on_diagnostics,
                                                         interfaces.DIAGNOSTICS_QOS)
        self.sent_stamps: list[int] = []
        self.received: list[tuple[int, float, int, int]] = []
        #: Lockstep watermarks: (stamp ns, how many controls had arrived before it).
        self.watermarks: list[tuple[int, int]] = []
        self.status: dict[str, str] = {}
        #: The stamp of the latest status (ns): in lockstep the relay's latest /clock tick, 0
        #: before it has heard one.
        self.status_stamp_ns = 0
        self.ticks = 0
        self.published = 0

    def _on_output(self, msg: AccelStamped) -> None:
        if msg.header.frame_id == interfaces.WATERMARK_FRAME:
            assert math.isnan(msg.accel.linear.x), msg
            self.watermarks.append((interfaces.stamp_ns(msg.header.stamp), len(self.received)))
            return
        self.received.append((interfaces.stamp_ns(msg.header.stamp), msg.accel.linear.x,
                              time.time_ns(), self.ticks - 1))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == STATUS_NAME:
                self.status_stamp_ns = interfaces.stamp_ns(msg.header.stamp)
                self.status = {'level': status.level[0], 'message': status.message,
                               **{value.key: value.value for value in status.values}}

    def spin_once(self) -> None:
        self.executor.spin_once(timeout_sec=0.01)

    def advance(self) -> None:
        """Lockstep: publish the next /clock tick and spin once."""
        self.publish_tick(self.ticks * PERIOD_NS)
        self.spin_once()

    def wait_for_relay(self, relay, lockstep=False) -> None:
        """
        Wait until the link is connected in both directions.

        This side's endpoints matched the relay's, and the relay's status says its input (and
        /clock) matched this side's. In lockstep this publishes ticks meanwhile, as a plant would,
        until the relay's status is stamped with one of them (it hears /clock: a match on the
        relay's side alone is not enough, the ticks published before this side had matched the
        relay are lost, and a delay-0 run would be over before the first tick reached it).
        """
        def connected():
            # In lockstep, the relay's own /clock subscription (it uses no TimeSource).
            clock_subscribers = 1 if lockstep else 0
            return (self.controls.get_subscription_count() >= 1
                    and self.clock.get_subscription_count() >= clock_subscribers
                    and self.output.get_publisher_count() >= 1
                    and self.diagnostics.get_publisher_count() >= 1
                    and int(self.status.get('input_publishers', 0)) >= 1
                    and int(self.status.get('clock_publishers', 1)) >= 1
                    and (not lockstep or self.status_stamp_ns > 0))

        wait_until(connected, DISCOVERY_TIMEOUT_S,
                   f'the relay connected; last status {self.status}'
                   f'\n{relay.output_tail()}', step=self.advance if lockstep else self.spin_once)

    def publish_control(self, stamp_ns: int) -> None:
        msg = AccelStamped()
        msg.header.stamp = interfaces.to_stamp(stamp_ns)
        msg.header.frame_id = 'vehicle_0'
        msg.accel.linear.x = float(self.published)
        self.controls.publish(msg)
        self.sent_stamps.append(stamp_ns)
        self.published += 1

    def publish_tick(self, tick_ns: int) -> None:
        self.clock.publish(Clock(clock=interfaces.to_stamp(tick_ns)))
        self.ticks += 1

    def publish_at_rate(self, count: int, period_s: float) -> None:
        """
        Publish ``count`` controls stamped with the wall time, one every ``period_s``.

        From a timer of this node (driven by :meth:`spin_once`).
        """
        def publish():
            if self.published >= count:
                timer.cancel()
                return
            self.publish_control(time.time_ns())
        timer = self.node.create_timer(period_s, publish)

    def wait_for_status(self, what, predicate, relay, timeout_s=10.0, step=None) -> dict:
        return wait_until(lambda: self.status if self.status and predicate(self.status) else None,
                          timeout_s, f'a {STATUS_NAME} status with {what}; last: {self.status}\n'
                                     f'{relay.output_tail()}', step=step or self.spin_once)

    def destroy(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def ends(rclpy_context):
    ends = LinkEnds(rclpy_context)
    yield ends
    ends.destroy()


def run_realtime(process_group, ends, count, period_s, **parameters):
    """
    Start a realtime relay and publish ``count`` controls to it, one every ``period_s``.

    Return the relay.
    """
    relay = start_relay(process_group, priority=REALTIME_PRIORITY, mode='realtime',
                        stats_period_s=0.2, **parameters)
    ends.wait_for_relay(relay)
    ends.publish_at_rate(count, period_s)
    wait_until(lambda: ends.published >= count, 2 * count * period_s + 10.0,
               f'{count} controls published', step=ends.spin_once)
    return relay


@pytest.mark.slow
@pytest.mark.realtime
def test_realtime_constant_delay_is_met(process_group, ends):
    """
    Check that the median scheduling error is asserted within 2 ms.

    The p99 is printed, not asserted: on this shared 2-core machine it is 0.5-0.9 ms when quiet but
    rare 10 ms OS scheduling outliers push it to 2-4 ms in some runs (docs/performance.md), and a
    speed target belongs to a benchmark.
    """
    count, delay_s = 600, 0.2
    relay = start_relay(process_group, priority=REALTIME_PRIORITY, mode='realtime',
                        delay_s=delay_s, stats_period_s=0.5)
    ends.wait_for_relay(relay)
    cpu_before, wall_before = cpu_seconds(relay.pid), time.monotonic()
    ends.publish_at_rate(count, 0.01)
    wait_until(lambda: len(ends.received) >= count, count * 0.01 + 15.0,
               f'{count} relayed controls\n{relay.output_tail()}', step=ends.spin_once)
    cpu_share = (cpu_seconds(relay.pid) - cpu_before) / (time.monotonic() - wall_before)

    assert [stamp for stamp, _, _, _ in ends.received] == ends.sent_stamps, 'stamps changed'
    assert [value for _, value, _, _ in ends.received] == [float(i) for i in range(count)]

    # The relay's own measure: achieved delay = wall time of publication - stamp.
    status = ends.wait_for_status(f'{count} delivered',
                                  lambda s: s['delivered'] == str(count), relay)
    relay_errors_ms = [float(status[f'delivery_error_{q}_s']) * 1e3 for q in ('p50', 'p99', 'max')]
    # End to end: the relay's scheduling plus DDS and this process's Python executor.
    errors_s = np.array([(received - stamp) / 1e9 - delay_s
                         for stamp, _, received, _ in ends.received])
    e2e_errors_ms = [q * 1e3 for q in (*np.percentile(errors_s, [50, 99]), errors_s.max())]
    print(
        '\nrealtime constant 0.2 s, {} controls at 100 Hz, SCHED_FIFO priority {}; achieved - 0.2 '
        's p50/p99/max: relay {:.3f}/{:.3f}/{:.3f} ms, end to end {:.3f}/{:.3f}/{:.3f} ms; relay '
        'CPU '
        '{:.1%} of a core; load average {:.2f}'.format(count, REALTIME_PRIORITY, *relay_errors_ms,
                                                       *e2e_errors_ms, cpu_share,
                                                       os.getloadavg()[0]))
    assert relay_errors_ms[0] < TIMING_TOLERANCE_S * 1e3, status
    assert abs(float(status['delay_p50_s']) - delay_s) < TIMING_TOLERANCE_S, status
    assert errors_s.min() >= 0.0, 'a control was delivered before its due time'
    assert status['level'] == 0, status
    assert (status['received'], status['dropped'], status['late']) == (str(count), '0', '0')
    assert (status['mode'], status['delay_model'], status['delay_s']) == ('realtime', 'constant',
                                                                          '0.2')
    assert process_group.stop(relay) == 0, relay.output_tail()


@pytest.mark.slow
@pytest.mark.realtime
def test_realtime_uniform_jitter_follows_the_seeded_draws_within_bounds(process_group, ends):
    count, seed = 500, 7
    link = {'delay_model': 'uniform', 'delay_s': 0.1, 'jitter_s': 0.05}
    relay = run_realtime(process_group, ends, count, 0.01, seed=seed, **link)
    wait_until(lambda: len(ends.received) >= count, 10.0, f'{count} relayed controls\n'
               f'{relay.output_tail()}', step=ends.spin_once)

    fates = predicted_fates(seed, **link)
    drawn = np.array([next(fates).delay_s for _ in range(count)])
    assert drawn.min() >= 0.05 and drawn.max() <= 0.1
    assert drawn.min() < 0.052 and drawn.max() > 0.098
    achieved_s = {
        int(value): (received - stamp) / 1e9
        for stamp, value, received, _ in ends.received
    }
    assert sorted(achieved_s) == list(range(count))
    errors_s = np.array([achieved_s[i] for i in range(count)]) - drawn
    assert errors_s.min() >= 0.0, 'a control was delivered before its drawn delay'

    # Within the bounds, up to the scheduling error: relay side, achieved delay = wall time of
    # publication - receipt.
    status = ends.wait_for_status(f'{count} delivered', lambda s: s['delivered'] == str(count),
                                  relay)
    assert float(status['delivery_error_p50_s']) < TIMING_TOLERANCE_S, status
    assert 0.05 <= float(status['delay_p50_s']) <= 0.1, status
    assert float(status['delay_p99_s']) <= 0.1 + OUTLIER_TOLERANCE_S, status
    assert status['level'] == 0 and status['late'] == '0', status
    # Jitter larger than the period reorders: delivery follows due times, not stamps.
    order = [int(value) for _, value, _, _ in ends.received]
    assert order != sorted(order)
    # (Due times count from receipt in realtime, which trails the stamp by the transport's
    # latency; release in due order is checked exactly by the lockstep tests.)
    assert process_group.stop(relay) == 0, relay.output_tail()


@pytest.mark.slow
@pytest.mark.realtime
def test_realtime_loss_drops_the_seeded_fifth_and_diagnostics_say_so(process_group, ends):
    count, seed, probability = 1000, 3, 0.2
    relay = run_realtime(process_group, ends, count, 0.005, seed=seed, delay_s=0.01,
                         loss_probability=probability)
    fates = predicted_fates(seed, delay_s=0.01, loss_probability=probability)
    kept = [index for index in range(count) if not next(fates).lost]
    status = ends.wait_for_status(f'{count} received', lambda s: s['received'] == str(count) and
                                  s['delivered'] == str(len(kept)), relay)
    # the status can come before the last deliveries reach this subscriber
    wait_until(lambda: len(ends.received) >= len(kept), scaled(10.0),
               f'{len(kept)} relayed controls', step=ends.spin_once)

    dropped = count - len(kept)
    assert abs(dropped / count - probability) < 4 * math.sqrt(probability *
                                                              (1 - probability) / count)
    assert sorted(int(value) for _, value, _, _ in ends.received) == kept
    assert status['dropped'] == str(dropped)
    assert status['level'] == 1 and f'{dropped} dropped' in status['message'], status
    assert status['loss_probability'] == '0.2'
    assert process_group.stop(relay) == 0, relay.output_tail()


def first_tick_at_or_after(due_ns):
    """Index of the first /clock tick (every PERIOD_NS from 0) at or after ``due_ns``."""
    return -(-due_ns // PERIOD_NS)


def expected_releases(count, seed, **link):
    """
    Return what a lockstep relay driven by :func:`run_lockstep` releases (core model).

    ``[(stamp_ns - t0, value, tick index - n0)]`` in release order (tick, then stamp, then arrival:
    a copy after its original).
    """
    fates = predicted_fates(seed, **link)
    releases = []
    for n in range(count):
        fate = next(fates)
        if not fate.lost:
            for delay_s in [fate.delay_s] + ([] if fate.duplicate_delay_s is None
                                             else [fate.duplicate_delay_s]):
                due_ns = n * PERIOD_NS + interfaces.seconds_to_ns(delay_s)
                releases.append((n * PERIOD_NS, float(n), first_tick_at_or_after(due_ns)))
    return sorted(releases, key=lambda release: (release[2], release[0]))  # stable


def run_lockstep(process_group, ends, name, count, seed, **link):
    """
    Drive a lockstep relay as the plant and vehicle 0 do and return what it released.

    After the warm-up ticks of :meth:`LinkEnds.wait_for_relay`, tick n0 + n publishes /clock
    ``(n0 + n) * PERIOD_NS`` and then, for n < count, the control stamped with it (value n); the
    next tick waits until every control (and copy) that the link model makes due by this tick
    has arrived. Returns ``[(stamp_ns - t0, value, tick index - n0)]`` in arrival order, where
    t0 = n0 * PERIOD_NS, and the relay's last status.
    """
    relay = start_relay(process_group, name, mode='lockstep', seed=seed, stats_period_s=0.05,
                        **link)
    ends.wait_for_relay(relay, lockstep=True)
    n0 = ends.ticks
    due_by_tick: dict[int, int] = {}
    for _, _, tick in expected_releases(count, seed, **link):
        due_by_tick[tick] = due_by_tick.get(tick, 0) + 1
    expected = 0
    for n in range(max(due_by_tick) + 1):
        ends.publish_tick((n0 + n) * PERIOD_NS)
        if n < count:
            ends.publish_control((n0 + n) * PERIOD_NS)
        expected += due_by_tick.get(n, 0)
        wait_until(lambda: len(ends.received) >= expected, 5.0,
                   f'{expected} controls released by tick {n}\n{relay.output_tail()}',
                   step=ends.spin_once)
    delivered = sum(due_by_tick.values())
    status = ends.wait_for_status(f'{delivered} delivered',
                                  lambda s: s['delivered'] == str(delivered), relay,
                                  step=ends.advance)
    assert process_group.stop(relay) == 0, relay.output_tail()
    t0 = n0 * PERIOD_NS
    # Every control due by a watermark's stamp came before it; one watermark per tick with a
    # control.
    releases = expected_releases(count, seed, **link)
    for stamp, before in ends.watermarks:
        if stamp >= t0:
            due = sum(tick <= (stamp - t0) // PERIOD_NS for _, _, tick in releases)
            assert before >= due, \
                f'watermark {stamp - t0} ns came after {before} controls, {due} were due'
    watermarked = [(stamp - t0) // PERIOD_NS for stamp, _ in ends.watermarks
                   if t0 <= stamp < t0 + count * PERIOD_NS]
    if 'theta_s' not in link:  # a watermark at every tick
        assert watermarked == list(range(count))
    else:  # only at the ticks whose control (stamped tick - theta) is lost or not released yet
        m = round(link['theta_s'] * 1e9) // PERIOD_NS
        in_time = {
            stamp // PERIOD_NS
            for stamp, _, tick in releases if tick <= stamp // PERIOD_NS + m
        }
        assert watermarked == [n for n in range(count) if n - m not in in_time]
    return [(stamp - t0, value, tick - n0) for stamp, value, _, tick in ends.received], status


@pytest.mark.slow
@pytest.mark.parametrize('delay_s', [0.0, 0.025, 0.03])
def test_lockstep_constant_delay_releases_at_the_first_tick_after_due(
        process_group, ends, delay_s):
    count = 40
    released, status = run_lockstep(process_group, ends, 'relay', count, 0, delay_s=delay_s)
    delay_ticks = first_tick_at_or_after(interfaces.seconds_to_ns(delay_s))
    assert released == [(n * PERIOD_NS, float(n), n + delay_ticks) for n in range(count)]
    assert (status['received'], status['delivered'], status['late']) == (str(count), str(count),
                                                                         '0')
    assert float(status['delay_max_s']) == pytest.approx(delay_ticks * PERIOD_NS / 1e9)
    assert status['level'] == 0 and status['mode'] == 'lockstep'


@pytest.mark.slow
def test_lockstep_seeded_jitter_is_released_in_stamp_order_and_reproducibly(
        process_group, rclpy_context):
    count, seed = 60, 11
    link = {'delay_model': 'uniform', 'delay_s': 0.05, 'jitter_s': 0.045, 'loss_probability': 0.1}
    runs = []
    for name in ('relay_first', 'relay_second'):
        # Fresh ends per run: the controls publisher is transient local and would replay the
        # first run's controls to the second relay.
        ends = LinkEnds(rclpy_context)
        try:
            runs.append(run_lockstep(process_group, ends, name, count, seed, **link)[0])
        finally:
            ends.destroy()
    first, second = runs

    expected = expected_releases(count, seed, **link)
    assert first == expected
    assert len({tick for _, _, tick in first}) < len(first), 'no tick released two controls'
    assert [stamp for stamp, _, _ in first] != sorted(stamp
                                                      for stamp, _, _ in first), 'no reordering'
    assert second == first


@pytest.mark.slow
def test_lockstep_duplicates_reordering_and_an_outage_are_the_core_models_fates(
        process_group, ends):
    count, seed = 80, 21
    link = {
        'delay_s': 0.02,
        'duplicate_probability': 0.25,
        'duplicate_delay_s': 0.015,
        'reorder_probability': 0.2,
        'reorder_delay_s': 0.035,
        'outages_s': [0.3, 0.4]
    }
    released, status = run_lockstep(process_group, ends, 'relay', count, seed, **link)

    expected = expected_releases(count, seed, **link)
    assert released == expected
    fates = list(itertools.islice(predicted_fates(seed, **link), count))
    # The outage loses exactly the controls sent in [0.3 s, 0.4 s) of link time, and only those.
    assert [n for n, fate in enumerate(fates) if fate.lost] == list(range(30, 40))
    values = [value for _, value, _ in released]
    copies = [n for n in range(count) if values.count(float(n)) == 2]
    assert copies == [n for n, fate in enumerate(fates) if fate.duplicate_delay_s is not None]
    assert len(copies) >= 5, 'too few copies to show duplicates'
    # Out of order: a control published after a newer one.
    stamps = [stamp for stamp, _, _ in released]
    out_of_order = sum(stamp < max(stamps[:i]) for i, stamp in enumerate(stamps) if i)
    assert out_of_order >= 5, 'too few controls out of order to show reordering'
    reordered = sum(fate.reordered for fate in fates if not fate.lost)
    assert {key: status[key] for key in ('received', 'delivered', 'dropped', 'lost_outage',
                                         'lost_burst', 'lost_random', 'duplicated', 'reordered',
                                         'spiked', 'out_of_order')} == {
        'received': str(count), 'delivered': str(len(expected)), 'dropped': '10',
        'lost_outage': '10', 'lost_burst': '0', 'lost_random': '0', 'duplicated': str(len(copies)),
        'reordered': str(reordered), 'spiked': '0', 'out_of_order': str(out_of_order)}
    assert status['level'] == 1 and status['outages_s'] == '[0.3, 0.4)', status
    assert '10 dropped' in status['message'] and 'duplicated' in status['message'], status


@pytest.mark.slow
def test_lockstep_watermarks_go_out_only_when_the_control_theta_ago_is_missing(
        process_group, ends):
    count, seed = 80, 5
    link = {
        'delay_model': 'uniform',
        'delay_s': 0.03,
        'jitter_s': 0.03,
        'loss_probability': 0.2,
        'theta_s': 0.02
    }
    run_lockstep(process_group, ends, 'relay', count, seed, **link)  # asserts which ticks got one
    assert 5 < len([stamp for stamp, _ in ends.watermarks]) < count


@pytest.mark.slow
def test_lockstep_zero_delay_is_released_on_receipt_without_a_tick(process_group, ends):
    relay = start_relay(process_group, mode='lockstep', delay_s=0.0, stats_period_s=0.05)
    ends.wait_for_relay(relay, lockstep=True)
    for n in range(5):
        ends.publish_control((ends.ticks + 10 + n) * PERIOD_NS)  # stamps ahead of the clock
    wait_until(lambda: len(ends.received) >= 5, 5.0, f'5 controls with delay 0, no tick published'
               f'\n{relay.output_tail()}', step=ends.spin_once)
    assert [stamp for stamp, _, _, _ in ends.received] == ends.sent_stamps
    status = ends.wait_for_status('5 delivered', lambda s: s['delivered'] == '5', relay,
                                  step=ends.advance)
    assert status['late'] == '0' and status['level'] == 0, status


@pytest.mark.slow
def test_lockstep_overdue_control_is_released_on_receipt_late_if_a_tick_was_missed(
        process_group, ends):
    relay = start_relay(process_group, mode='lockstep', delay_s=0.03, stats_period_s=0.05)
    ends.wait_for_relay(relay, lockstep=True)
    for _ in range(10):
        ends.advance()
    latest = ends.ticks - 1
    # Due at the latest tick: released on receipt (or on that tick, should the relay not have
    # it yet), on time. Due 5 ticks before it: released on receipt, late.
    ends.publish_control((latest - 3) * PERIOD_NS)
    ends.publish_control((latest - 8) * PERIOD_NS)
    wait_until(lambda: len(ends.received) >= 2, 5.0, f'2 overdue controls, no tick published'
               f'\n{relay.output_tail()}', step=ends.spin_once)
    assert [stamp for stamp, _, _, _ in ends.received] == ends.sent_stamps
    assert {tick for _, _, _, tick in ends.received} == {latest}
    status = ends.wait_for_status('2 delivered', lambda s: s['delivered'] == '2', relay,
                                  step=ends.advance)
    assert (status['late'], status['level']) == ('1', 1), status
    assert float(status['delay_max_s']) == pytest.approx(0.08), status


@pytest.mark.slow
def test_bytes_that_are_not_little_endian_cdr_are_refused_and_counted(process_group, ends):
    relay = start_relay(process_group, mode='lockstep', delay_s=0.0, stats_period_s=0.05)
    ends.wait_for_relay(relay, lockstep=True)
    control = AccelStamped()
    control.header.stamp = interfaces.to_stamp(ends.ticks * PERIOD_NS)
    big_endian = b'\x00\x00'  # the representation identifier of plain CDR, big endian
    ends.controls.publish(big_endian + serialize_message(control)[2:])
    ends.clock.publish(big_endian + serialize_message(Clock(clock=control.header.stamp))[2:])
    ends.publish_control(ends.ticks * PERIOD_NS)
    wait_until(lambda: len(ends.received) >= 1, 5.0, f'the good control\n{relay.output_tail()}',
               step=ends.spin_once)
    status = ends.wait_for_status('2 rejected_encoding', lambda s: s['rejected_encoding'] == '2',
                                  relay, step=ends.advance)
    assert (status['level'], status['received'], status['delivered']) == (1, '1', '1'), status
    assert '2 rejected encoding' in status['message'], status
    assert [stamp for stamp, _, _, _ in ends.received] == ends.sent_stamps
    assert relay.stderr().count(
        'refused a message: expected the encapsulation header 00 01') == 1, relay.output_tail()
    assert process_group.stop(relay) == 0, relay.output_tail()


@pytest.mark.slow
@pytest.mark.parametrize(('parameters', 'named'), [
    ({'delay_s': -0.1}, 'delay_s'),
    ({'loss_probability': 1.5}, 'loss_probability'),
    ({'mode': 'fast'}, 'mode'),
    ({'delay_s': 1}, 'delay_s'),
    ({'delay_model': 'uniform', 'delay_s': 0.1, 'jitter_s': 0.2}, 'jitter_s'),
    ({'ge_p_bad_to_good': 1.5}, 'ge_p_bad_to_good'),
    ({'reorder_probability': 0.1}, 'reorder_delay_s'),
    ({'outages_s': '[1.0, 2.0, 3.0]'}, 'outages_s'),
    ({'outages_s': '[2.0, 1.0]'}, 'outages_s'),
])
def test_bad_parameter_exits_non_zero_naming_it(process_group, parameters, named):
    relay = start_relay(process_group, **parameters)
    returncode = relay.wait(10.0)
    assert returncode == 2, relay.output_tail()
    assert f'delay_relay: parameter {named}: expected' in relay.stderr(), relay.output_tail()
    assert 'Traceback' not in relay.stderr(), relay.output_tail()


@pytest.mark.slow
@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_relay_holding_messages_exits_promptly_on_signal(process_group, ends, mode, signum):
    relay = start_relay(process_group, mode=mode, delay_s=5.0, stats_period_s=0.1)
    lockstep = mode == 'lockstep'
    ends.wait_for_relay(relay, lockstep)
    for _ in range(5):
        ends.publish_control(ends.ticks * PERIOD_NS if lockstep else time.time_ns())
    ends.wait_for_status('5 held', lambda s: s['held'] == '5', relay,
                         step=ends.advance if lockstep else ends.spin_once)

    sent_at = time.monotonic()
    relay.send_signal(signum)
    returncode = relay.wait(EXIT_BUDGET_S)
    assert time.monotonic() - sent_at < EXIT_BUDGET_S
    assert returncode == 0, relay.output_tail()
    assert 'Traceback' not in relay.stderr(), relay.output_tail()


@pytest.mark.slow
@pytest.mark.realtime
def test_a_relay_paced_at_half_delays_by_twice_its_delay_in_wall_time(process_group, ends):
    """At pace 0.5 a 0.1 s delay of simulated time takes 0.2 s of wall time (core.pacing)."""
    count, delay_s, pace = 50, 0.1, 0.5
    relay = start_relay(process_group, priority=REALTIME_PRIORITY, mode='realtime', pace=pace,
                        delay_s=delay_s, stats_period_s=0.2)
    ends.wait_for_relay(relay)
    start = ends.node.create_publisher(Clock, interfaces.START_TIME, interfaces.LATCHED_QOS)
    t0_ns = time.time_ns()
    start.publish(Clock(clock=interfaces.to_stamp(t0_ns)))
    wait_until(lambda: start.get_subscription_count() >= 1, DISCOVERY_TIMEOUT_S,
               'the relay subscribed to the start', step=ends.spin_once)
    sent_wall_ns = []

    def publish():
        if ends.published >= count:
            timer.cancel()
            return
        now_ns = time.time_ns()
        sent_wall_ns.append(now_ns)
        ends.publish_control(t0_ns + (now_ns - t0_ns) // 2)  # the simulated time of now
    timer = ends.node.create_timer(0.02, publish)
    wait_until(lambda: len(ends.received) >= count, 2 * count * 0.02 + 15.0,
               f'{count} relayed controls\n{relay.output_tail()}', step=ends.spin_once)
    assert [stamp for stamp, _, _, _ in ends.received] == ends.sent_stamps, 'stamps changed'
    wall_delays_s = np.array([(received - sent) / 1e9 for (_, _, received, _), sent
                              in zip(ends.received, sent_wall_ns)])
    assert wall_delays_s.min() >= delay_s / pace - 0.001, 'delivered before its paced due time'
    assert np.median(wall_delays_s) == pytest.approx(delay_s / pace, abs=OUTLIER_TOLERANCE_S)
    # The relay's own measure is in simulated time: the configured delay.
    status = ends.wait_for_status(f'{count} delivered',
                                  lambda s: s['delivered'] == str(count), relay)
    assert abs(float(status['delay_p50_s']) - delay_s) < TIMING_TOLERANCE_S, status
    assert process_group.stop(relay) == 0, relay.output_tail()
