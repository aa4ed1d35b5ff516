r"""
Message definitions and type hashes for MCAP schemas, read from the installed interface files.

rosbag2 (``LocalMessageDefinitionSource``) stores each topic type as one self-contained
``ros2msg`` text: the root ``.msg`` file first, then every type it depends on, recursively and
once each, as ``\n`` + 80 ``=`` + ``\nMSG: pkg/Name\n`` + that type's ``.msg`` text. The
dependencies of one definition are visited in sorted order, depth first, and named as they are
written in the field (``std_msgs/Header``; a bare ``Accel`` in geometry_msgs becomes
``geometry_msgs/Accel``). Types with no ``.msg`` fall back to the same layout in ``ros2idl``
with ``IDL: pkg/msg/Name`` headers, the root one included. This module does the same from the
``share/<pkg>/msg/`` folders found through ``AMENT_PREFIX_PATH``.
"""
import functools
import json
import os
from pathlib import Path
import re

from platoon_ros.bag.errors import BagError

SEPARATOR = '=' * 80 + '\n'

# A field type at the start of a .msg line: "pkg/Name" in "pkg/Name[] values", "Accel" in
# "Accel accel"; the same pattern rosbag2 uses, so the dependency sets agree.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
# A dependency of an .idl file: "pkg/msg/Name" in '#include "pkg/msg/Name.idl"'.
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$')
_MAX_DEPTH = 50


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """
    Split ``pkg/msg/Name`` or ``pkg/Name`` into (package, interface kind, name).

    :param type_name: a ROS interface type name.
    :raises BagError: if the name is not of either form.
    """
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f'message type {type_name!r} is not of the form pkg/msg/Name')
    package, kind, name = match.groups()
    return package, kind or 'msg', name


def _prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


def find_interface_file(type_name: str, extension: str) -> Path | None:
    """
    Return the first ``<prefix>/share/<pkg>/<kind>/<Name><extension>`` on ``AMENT_PREFIX_PATH``.

    :param type_name: ``pkg/msg/Name`` or ``pkg/Name``.
    :param extension: ``.msg``, ``.idl`` or ``.json``.
    :return: the path, or None if no prefix has it.
    """
    package, kind, name = split_type_name(type_name)
    for prefix in _prefixes():
        candidate = prefix / 'share' / package / kind / (name + extension)
        if candidate.is_file():
            return candidate
    return None


def _msg_dependencies(text: str, package: str) -> list[str]:
    found = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


def _idl_dependencies(text: str) -> list[str]:
    return sorted({match.group(1) for match in _IDL_INCLUDE.finditer(text)})


class _MissingDefinition(Exception):
    """No interface file for the type named in args[0]."""


def _full_text(root: str, extension: str, header: str) -> str:
    """
    Concatenate the ``extension`` files of ``root`` and its dependencies as rosbag2 does.

    :raises _MissingDefinition: naming the first type whose file is not installed.
    """
    seen: set[str] = set()

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f'dependencies of {root} nest deeper than {_MAX_DEPTH} levels')
        path = find_interface_file(type_name, extension)
        if path is None:
            raise _MissingDefinition(type_name)
        text = path.read_text(encoding='utf-8')
        package = split_type_name(type_name)[0]
        deps = (_msg_dependencies(text, package) if extension == '.msg'
                else _idl_dependencies(text))
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                text += '\n' + SEPARATOR + f'{header}: {dep}\n' + append(dep, depth - 1)
        return text

    return append(root, _MAX_DEPTH)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> tuple[str, str]:
    """
    Return the self-contained definition of ``type_name`` as rosbag2 stores it in an MCAP schema.

    :param type_name: ``pkg/msg/Name``.
    :return: (schema encoding ``ros2msg`` or ``ros2idl``, definition text).
    :raises BagError: if the ``.msg`` files, and then the ``.idl`` files, of the type or of a
        type it uses are not installed.
    """
    try:
        return 'ros2msg', _full_text(type_name, '.msg', 'MSG')
    except _MissingDefinition as msg_missing:
        try:
            return 'ros2idl', SEPARATOR + f'IDL: {type_name}\n' + _full_text(
                type_name, '.idl', 'IDL')
        except _MissingDefinition:
            package, kind, name = split_type_name(msg_missing.args[0])
            raise BagError(
                f'no definition of {type_name}: share/{package}/{kind}/{name}.msg (or .idl) '
                f'is on no AMENT_PREFIX_PATH prefix '
                f'({os.environ.get("AMENT_PREFIX_PATH", "")!r})') from None


@functools.lru_cache(maxsize=None)
def type_description_hash(type_name: str) -> str:
    """
    Return the ``RIHS01_...`` type hash of ``type_name`` from its ``.json`` type description.

    :param type_name: ``pkg/msg/Name``.
    :return: the hash string, or ``''`` when no ``.json`` file is installed (as rosbag2 records
        a topic whose publishers do not report a hash).
    """
    path = find_interface_file(type_name, '.json')
    if path is None:
        return ''
    package, kind, name = split_type_name(type_name)
    full_name = f'{package}/{kind}/{name}'
    try:
        hashes = json.loads(path.read_text(encoding='utf-8'))['type_hashes']
    except (OSError, ValueError, KeyError) as exc:
        raise BagError(f'{path}: not a type description file with type_hashes ({exc})') from exc
    for entry in hashes:
        if entry.get('type_name') == full_name:
            return entry['hash_string']
    raise BagError(f'{path}: has no type hash for {full_name}')
