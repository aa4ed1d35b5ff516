"""
parameter_tables: the parameter tables of docs/interfaces.md.

Generated from what the nodes declare.

``python -m platoon_ros.nodes.parameter_tables [--check] [DOC]`` builds the vehicle (a leader and a
follower), the plant and the delay relay in this process with their default parameters, lists what
each declared (:func:`platoon_ros.nodes.parameters.parameter_rows`: name, type, default, range,
description) and writes the tables between the markers ``<!-- parameters: NODE -->`` and ``<!-- end
parameters: NODE -->`` of DOC (default: docs/interfaces.md of this checkout). With ``--check`` it
writes nothing and exits 1, naming the tables, if the document is not current
(test/nodes/test_parameter_tables.py checks the same). Run it under ``source scripts/ros_env.sh``:
the nodes join the ROS domain of the environment for as long as they are listed.
"""
import argparse
from pathlib import Path
import re
import sys

from platoon_ros.nodes.delay_relay import DelayRelay
from platoon_ros.nodes.parameters import parameter_rows
from platoon_ros.nodes.plant import PlantNode
from platoon_ros.nodes.vehicle import VehicleNode
import rclpy
from rclpy.parameter import Parameter

DOC = Path(__file__).resolve().parents[2] / 'docs' / 'interfaces.md'
HEADER = ('parameter', 'type', 'default', 'range', 'meaning')
#: The nodes of each table: (title of the instance's rows, class, namespace, parameter overrides).
INSTANCES = {
    'vehicle': (('follower', VehicleNode, '/vehicle_1', {}), ('leader', VehicleNode, '/vehicle_0',
                                                              {
                                                                  'index': 0
                                                              })),
    'plant': (('', PlantNode, '/', {}), ),
    'delay_relay': (('', DelayRelay, '/vehicle_1', {}), ),
}


def node_rows(context, cls, namespace, overrides):
    """
    Return the parameter rows of a node of class ``cls``.

    The parameter rows of a node of class ``cls`` built in rclpy ``context`` and ``namespace`` with
    ``overrides`` (name -> value).
    """
    node = cls(
        context=context, namespace=namespace,
        parameter_overrides=[Parameter(name, value=value) for name, value in overrides.items()])
    try:
        return parameter_rows(node)
    finally:
        node.destroy_node()


def table(context, instances):
    """
    Return the markdown table of one node's instances.

    Each parameter once, in declaration order, its default from the first instance (built without
    overrides); a parameter only some instances declare says which in its meaning (``leader:``,
    ``follower:``).
    """
    rows = {}
    seen = {}
    for title, cls, namespace, overrides in instances:
        for row in node_rows(context, cls, namespace, overrides):
            rows.setdefault(row[0], row)
            seen.setdefault(row[0], []).append(title)
    lines = ['| ' + ' | '.join(HEADER) + ' |', '|' + '---|' * len(HEADER)]
    for name, (_, kind, default, limits, description) in rows.items():
        only = seen[name][0] if len(seen[name]) < len(instances) else ''
        meaning = f'{only}: {description}' if only else description
        cells = (f'`{name}`', kind, default, limits, meaning)
        lines.append('| ' + ' | '.join(cell.replace('|', '\\|') for cell in cells) + ' |')
    return '\n'.join(lines)


def render(text, tables):
    """
    ``text`` with each table put between its markers.

    ValueError if a node's markers are missing.
    """
    for node, body in tables.items():
        pattern = re.compile(
            rf'(<!-- parameters: {node} -->\n).*?(\n<!-- end parameters: {node} -->)', re.S)
        if not pattern.search(text):
            raise ValueError(f'{node}: expected the markers <!-- parameters: {node} --> and '
                             f'<!-- end parameters: {node} --> in the document')
        text = pattern.sub(lambda match: match.group(1) + body + match.group(2), text)
    return text


def tables(context):
    """
    Return the table of every node of :data:`INSTANCES`.

    Built in the initialised rclpy ``context``.
    """
    return {node: table(context, instances) for node, instances in INSTANCES.items()}


def main(args=None):
    """Write (or with ``--check`` compare) the parameter tables of the document."""
    parser = argparse.ArgumentParser(prog='parameter_tables', description=__doc__.split('\n\n')[0])
    parser.add_argument('doc', nargs='?', type=Path, default=DOC,
                        help='the document (default: %(default)s)')
    parser.add_argument('--check', action='store_true',
                        help='exit 1 if the document is not current')
    options = parser.parse_args(args)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        generated = tables(context)
    finally:
        context.try_shutdown()
    text = options.doc.read_text()
    current = render(text, generated)
    if current == text:
        return 0
    if options.check:
        stale = [node for node, body in generated.items() if body not in text]
        print(f'{options.doc}: parameter tables not current: {", ".join(stale)}; run python -m '
              f'platoon_ros.nodes.parameter_tables', file=sys.stderr)
        return 1
    options.doc.write_text(current)
    return 0


if __name__ == '__main__':
    sys.exit(main())
