"""
rosbag2 Jazzy metadata: ``metadata.yaml`` (version 9) and the offered-QoS YAML of a channel.

A QoS profile is kept as the mapping rosbag2 9 serializes (``rosbag2_storage/qos.cpp``): policy
names as lower-case strings (``keep_last``, ``reliable``, ``transient_local``, ``automatic``),
``depth`` an int, and the durations ``deadline``, ``lifespan`` and
``liveliness_lease_duration`` as ``{sec, nsec}``; "infinite" is ``{sec: 9223372036, nsec:
854775807}`` (RMW_DURATION_INFINITE) and "unspecified" ``{sec: 0, nsec: 0}``.
"""
from dataclasses import dataclass, field
from typing import Any

import yaml

METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}

QosProfile = dict[str, Any]


def default_qos_profile() -> QosProfile:
    """
    Return the QoS that ``rclpy`` gives ``create_publisher(type, topic, 10)``.

    In rosbag2's form.
    """
    return {
        'history': 'keep_last',
        'depth': 10,
        'reliability': 'reliable',
        'durability': 'volatile',
        'deadline': dict(INFINITE_DURATION),
        'lifespan': dict(INFINITE_DURATION),
        'liveliness': 'automatic',
        'liveliness_lease_duration': dict(INFINITE_DURATION),
        'avoid_ros_namespace_conventions': False,
    }


def qos_profiles_to_yaml(profiles: list[QosProfile]) -> str:
    """
    Return the ``offered_qos_profiles`` string of an MCAP channel: a YAML block sequence.

    :param profiles: one mapping per publisher, in the form of :func:`default_qos_profile`.
    """
    if not profiles:
        return ''
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).rstrip('\n')


def qos_profiles_from_yaml(text: str) -> list[QosProfile]:
    """
    Parse a channel's ``offered_qos_profiles`` string; ``''`` gives an empty list.

    :param text: the YAML written by :func:`qos_profiles_to_yaml` or by rosbag2 9.
    :raises ValueError: if it is not a YAML sequence of mappings.
    """
    if not text.strip():
        return []
    profiles = yaml.safe_load(text)
    if not isinstance(profiles, list) or not all(isinstance(p, dict) for p in profiles):
        raise ValueError(f'offered_qos_profiles is not a YAML list of mappings: {text[:80]!r}')
    return profiles


@dataclass
class TopicRecord:
    """What the bag knows of one topic: the ``topic_metadata`` of rosbag2 plus a count."""

    name: str
    type: str  # noqa: A003
    offered_qos_profiles: list[QosProfile]
    type_description_hash: str
    serialization_format: str = 'cdr'
    message_count: int = 0


@dataclass
class FileRecord:
    """One ``.mcap`` file of the bag: relative path, first log time (ns), span (ns), count."""

    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0


@dataclass
class BagSummary:
    """The content of ``rosbag2_bagfile_information`` (times in ns since the epoch)."""

    topics: list[TopicRecord] = field(default_factory=list)
    files: list[FileRecord] = field(default_factory=list)
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    custom_data: dict[str, str] = field(default_factory=dict)


def bag_information(summary: BagSummary) -> dict[str, Any]:
    """
    Return the mapping rosbag2 9 writes under ``rosbag2_bagfile_information``.

    The mapping rosbag2 9 writes under ``rosbag2_bagfile_information`` (and, alone, into the MCAP
    ``rosbag2`` metadata record as ``serialized_metadata``).

    The compression fields stay empty: they describe rosbag2's file or message compression,
    which ``ros2 bag play`` would undo; MCAP chunk compression is internal to each file.
    """
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': summary.duration_ns},
        'starting_time': {'nanoseconds_since_epoch': summary.starting_time_ns},
        'message_count': summary.message_count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': topic.name,
                    'type': topic.type,
                    'serialization_format': topic.serialization_format,
                    'offered_qos_profiles': topic.offered_qos_profiles,
                    'type_description_hash': topic.type_description_hash,
                },
                'message_count': topic.message_count,
            }
            for topic in summary.topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in summary.files],
        'files': [
            {
                'path': f.path,
                'starting_time': {'nanoseconds_since_epoch': f.starting_time_ns},
                'duration': {'nanoseconds': f.duration_ns},
                'message_count': f.message_count,
            }
            for f in summary.files
        ],
        'custom_data': dict(summary.custom_data) or None,
        'ros_distro': ROS_DISTRO,
    }


def dump_yaml(data: Any) -> str:
    """Block-style YAML with keys in insertion order, as yaml-cpp emits it."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


def metadata_yaml(summary: BagSummary) -> str:
    """Return the text of a bag's ``metadata.yaml``."""
    return dump_yaml({'rosbag2_bagfile_information': bag_information(summary)})
