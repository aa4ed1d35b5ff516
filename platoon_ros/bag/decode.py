"""Turn recorded CDR bytes into ROS message objects (needs rclpy and the message packages)."""
import importlib
from typing import Any

from platoon_ros.bag._schemas import split_type_name
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagMessage
from rclpy.serialization import deserialize_message


def message_class(type_name: str) -> type:
    """
    Return the Python class of ``pkg/msg/Name``, imported from ``pkg.msg``.

    :param type_name: ``pkg/msg/Name`` or ``pkg/Name``.
    :raises BagError: if the package or the class cannot be imported.
    """
    package, kind, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f'cannot import message type {type_name} as {package}.{kind}.{name} '
                       f'({exc})') from exc


def type_name(cls: type) -> str:
    """
    ``pkg/msg/Name`` of a ROS message class (imported from ``pkg.msg``).

    :func:`message_class` inverted.
    """
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


def decode(message: BagMessage) -> Any:
    """
    Deserialize a recorded message with rclpy.

    :param message: from :meth:`platoon_ros.bag.reader.BagReader.messages`.
    :raises BagError: if its type cannot be imported or its bytes do not deserialize.
    """
    cls = message_class(message.type)
    try:
        return deserialize_message(message.data, cls)
    except Exception as exc:  # rclpy raises plain RuntimeError-like errors from C
        raise BagError(f'{message.topic}: {len(message.data)} bytes do not deserialize as '
                       f'{message.type} ({exc})') from exc
