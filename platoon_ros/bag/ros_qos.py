"""
QoS between rclpy and the bag: record what publishers offer, choose what to request and offer.

The rules are rosbag2's (``Rosbag2QoS::adapt_request_to_offers`` and
``adapt_offer_to_recorded_offers``): a recorder asks for reliable and transient-local delivery
only when every publisher offers it, so that it connects to all of them; a player offers what
the recorded publishers offered when they all agreed on the policies that matter for
compatibility, and the rclpy default otherwise.
"""
from platoon_ros.bag._metadata import default_qos_profile
from platoon_ros.bag._metadata import QosProfile as BagQos
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.topic_endpoint_info import TopicEndpointInfo

_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
_POLICIES = {'history': HistoryPolicy, 'reliability': ReliabilityPolicy,
             'durability': DurabilityPolicy, 'liveliness': LivelinessPolicy}
# Policies whose mismatch can stop a subscription from connecting (history and lifespan do not).
_COMPATIBILITY_KEYS = ('reliability', 'durability', 'deadline', 'liveliness',
                       'liveliness_lease_duration')


def to_bag_qos(qos: QoSProfile) -> BagQos:
    """
    Return an rclpy profile in the form rosbag2 9 stores.

    An rclpy profile (e.g. a publisher's from ``get_publishers_info_by_topic``) in the form rosbag2
    9 stores; durations become ``{sec, nsec}``.
    """
    profile: BagQos = {
        'history': qos.history.name.lower(),
        'depth': int(qos.depth),
        'reliability': qos.reliability.name.lower(),
        'durability': qos.durability.name.lower(),
    }
    for key in ('deadline', 'lifespan'):
        profile[key] = _duration(getattr(qos, key))
    profile['liveliness'] = qos.liveliness.name.lower()
    profile['liveliness_lease_duration'] = _duration(qos.liveliness_lease_duration)
    profile['avoid_ros_namespace_conventions'] = bool(qos.avoid_ros_namespace_conventions)
    return profile


def from_bag_qos(profile: BagQos, depth: int | None = None) -> QoSProfile:
    """
    Return an rclpy profile from a recorded mapping; missing keys take the rclpy default's values.

    :param profile: a mapping as :func:`to_bag_qos` returns it.
    :param depth: if given, KEEP_LAST with this depth replaces the recorded history.
    :raises ValueError: naming the key whose value is not a known policy.
    """
    merged = {**default_qos_profile(), **profile}
    kwargs = {}
    for key, enum in _POLICIES.items():
        try:
            kwargs[key] = enum[str(merged[key]).upper()]
        except KeyError:
            raise ValueError(f'QoS {key}: {merged[key]!r} is not one of '
                             f'{[e.name.lower() for e in enum]}') from None
    for key in _DURATIONS:
        value = merged[key]
        kwargs[key] = Duration(seconds=int(value['sec']), nanoseconds=int(value['nsec']))
    kwargs['depth'] = int(merged['depth'])
    if depth is not None or kwargs['history'] in (HistoryPolicy.UNKNOWN,
                                                  HistoryPolicy.SYSTEM_DEFAULT):
        kwargs['history'] = HistoryPolicy.KEEP_LAST
        kwargs['depth'] = depth if depth is not None else 10
    kwargs['avoid_ros_namespace_conventions'] = bool(merged['avoid_ros_namespace_conventions'])
    return QoSProfile(**kwargs)


def subscription_qos(publishers: list[TopicEndpointInfo], depth: int) -> QoSProfile:
    """
    Return the QoS a recorder requests so that it connects to every publisher of a topic.

    :param publishers: from ``get_publishers_info_by_topic``.
    :param depth: KEEP_LAST queue depth, messages.
    """
    offers = [p.qos_profile for p in publishers]
    all_reliable = bool(offers) and all(
        q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    all_latched = bool(offers) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if all_reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if all_latched else DurabilityPolicy.VOLATILE)


def playback_qos(recorded: list[BagQos], depth: int) -> QoSProfile:
    """
    Return the QoS a player offers on a topic recorded with these publisher profiles.

    :param recorded: the topic's ``offered_qos_profiles``.
    :param depth: KEEP_LAST queue depth, messages.
    """
    if recorded and all(
            all(p.get(k) == recorded[0].get(k) for k in _COMPATIBILITY_KEYS) for p in recorded):
        return from_bag_qos(recorded[0], depth=depth)
    return from_bag_qos({}, depth=depth)


def _duration(duration: Duration) -> dict[str, int]:
    sec, nsec = divmod(duration.nanoseconds, 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}
