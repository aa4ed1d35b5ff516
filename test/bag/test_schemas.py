"""Schema texts are what rosbag2 writes: root first, then each dependency once, depth first."""
import re

from platoon_ros.bag import _schemas
from platoon_ros.bag.errors import BagError
import pytest

SEPARATOR = '=' * 80


def split_definition(text: str) -> tuple[str, list[tuple[str, str]]]:
    """(root text, [(dependency name, its text)]) of a ros2msg schema."""
    parts = text.split('\n' + SEPARATOR + '\n')
    deps = []
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        assert header.startswith('MSG: '), header
        deps.append((header[len('MSG: '):], body))
    return parts[0], deps


def msg_file(type_name: str) -> str:
    return _schemas.find_interface_file(type_name, '.msg').read_text()


def expected_order(root: str) -> list[str]:
    """
    Dependencies in rosbag2's order, derived independently.

    Sorted per definition, depth first, skipping the ones seen; field types parsed with a simple
    line-based reading of the .msg.
    """
    seen: list[str] = []

    def fields(type_name: str) -> list[str]:
        package = type_name.split('/')[0]
        found = set()
        for line in msg_file(type_name).splitlines():
            line = line.split('#')[0].strip()
            if not line or '=' in line.split()[0]:
                continue
            field_type = re.sub(r'\[.*\]$', '', line.split()[0])
            if field_type in ('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8',
                              'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'):
                continue
            found.add(field_type if '/' in field_type else f'{package}/{field_type}')
        return sorted(found)

    def visit(type_name: str) -> None:
        for dep in fields(type_name):
            if dep not in seen:
                seen.append(dep)
                visit(dep)

    visit(root)
    return seen


@pytest.mark.parametrize('type_name', [
    'geometry_msgs/msg/AccelStamped', 'sensor_msgs/msg/Range', 'geometry_msgs/msg/TwistStamped',
    'rosgraph_msgs/msg/Clock', 'diagnostic_msgs/msg/DiagnosticArray', 'std_msgs/msg/String'])
def test_definition_is_root_then_each_dependency_once(type_name):
    encoding, text = _schemas.message_definition(type_name)
    assert encoding == 'ros2msg'
    root, deps = split_definition(text)
    assert root == msg_file(type_name)
    names = [name for name, _ in deps]
    assert names == expected_order(type_name)
    assert len(names) == len(set(names))
    for name, body in deps:
        assert body == msg_file(name), name
        assert '/msg/' not in name  # rosbag2 names them as the fields do: pkg/Name


def test_accel_stamped_layout_matches_rosbag2():
    _, text = _schemas.message_definition('geometry_msgs/msg/AccelStamped')
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    # "Accel accel" in geometry_msgs resolves to geometry_msgs/Accel, visited before std_msgs.
    assert headers == ['MSG: geometry_msgs/Accel', 'MSG: geometry_msgs/Vector3',
                       'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert f'\n\n{SEPARATOR}\nMSG: geometry_msgs/Accel\n' in text


def test_type_hash_comes_from_the_type_description():
    assert _schemas.type_description_hash('std_msgs/msg/String') == (
        'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18')


def test_unknown_type_is_a_clear_error():
    with pytest.raises(BagError, match=r'no_such_msgs/msg/Thing\.msg'):
        _schemas.message_definition('no_such_msgs/msg/Thing')
    with pytest.raises(BagError, match='not of the form'):
        _schemas.message_definition('not a type')
