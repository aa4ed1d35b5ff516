"""QoS conversions between rclpy and the bag, and rosbag2's request/offer adaptation rules."""
from types import SimpleNamespace

from platoon_ros.bag import ros_qos
from platoon_ros.bag._metadata import default_qos_profile, qos_profiles_to_yaml
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
import yaml

INFINITE = Duration(nanoseconds=2**63 - 1)


def offer(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE):
    """Return a publisher endpoint as get_publishers_info_by_topic reports it (history unknown)."""
    return SimpleNamespace(qos_profile=QoSProfile(
        history=HistoryPolicy.UNKNOWN, depth=0, reliability=reliability, durability=durability,
        deadline=INFINITE, lifespan=INFINITE, liveliness=LivelinessPolicy.AUTOMATIC,
        liveliness_lease_duration=INFINITE))


def test_endpoint_qos_in_rosbag2_form_and_back():
    profile = ros_qos.to_bag_qos(offer(durability=DurabilityPolicy.TRANSIENT_LOCAL).qos_profile)
    assert profile == {**default_qos_profile(), 'history': 'unknown', 'depth': 0,
                       'durability': 'transient_local'}
    text = qos_profiles_to_yaml([profile])
    assert text.startswith('- history: unknown\n  depth: 0\n  reliability: reliable\n')
    assert yaml.safe_load(text) == [profile]
    qos = ros_qos.from_bag_qos(profile, depth=50)
    assert (qos.history, qos.depth) == (HistoryPolicy.KEEP_LAST, 50)
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.deadline.nanoseconds == 2**63 - 1


def test_recorder_requests_what_every_publisher_offers():
    latched = [offer(durability=DurabilityPolicy.TRANSIENT_LOCAL)] * 2
    qos = ros_qos.subscription_qos(latched, depth=100)
    assert (qos.reliability, qos.durability, qos.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 100)
    mixed = [offer(), offer(reliability=ReliabilityPolicy.BEST_EFFORT)]
    qos = ros_qos.subscription_qos(mixed + latched, depth=100)
    assert (qos.reliability, qos.durability) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)


def test_player_offers_the_recorded_qos_when_publishers_agreed():
    latched = {**default_qos_profile(), 'durability': 'transient_local'}
    qos = ros_qos.playback_qos([latched, dict(latched, history='unknown')], depth=10)
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    qos = ros_qos.playback_qos([latched, default_qos_profile()], depth=10)
    assert qos.durability == DurabilityPolicy.VOLATILE
    assert ros_qos.playback_qos([], depth=10).reliability == ReliabilityPolicy.RELIABLE
