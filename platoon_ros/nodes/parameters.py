"""
Declaring node parameters with descriptors, and one error type for bad values.

Each node declares its parameters in one place with :func:`declare` (a description, a type from the
default, a range for numbers) and validates cross-parameter rules right after; a bad value raises
:class:`ParameterError` naming the parameter and what was expected, which the node's ``main``
prints before exiting with status 2. The settings of core's dataclasses (platoon_ros.core.fields)
are declared from their fields by :func:`declare_settings` and built, checked by the scenario
schema's own code, by :func:`read_settings`: their names, defaults, descriptions and ranges are
written once, in core. :func:`parameter_rows` lists what a node declared, for the tables of
docs/interfaces.md.
"""
import math

from platoon_ros.core.fields import bounds, key, range_text, settings
from platoon_ros.core.scenario import dataclass_from_dict, ScenarioError
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter


class ParameterError(ValueError):
    """A node parameter with a value outside what the node accepts."""

    def __init__(self, node_name, parameter, message):
        self.parameter = parameter
        super().__init__(f'{node_name}: parameter {parameter}: {message}')


def declare(node, name, default, description, low=None, high=None, choices=None, constraint=None):
    """
    Declare parameter ``name`` with a descriptor and return its value.

    :param default: the default value; its type is the parameter's type (float, int, bool, str,
        or a list of floats); or a ``Parameter.Type`` for a parameter without default (its
        value is then None when unset).
    :param low, high: inclusive range for a float or int parameter (shown by ``ros2 param
        describe``).
    :param choices: allowed values of a string parameter.
    :param constraint: the range in words (``> 0``) where ``low`` and ``high`` cannot say it all;
        checked by the caller.
    """
    descriptor = ParameterDescriptor(description=description, additional_constraints=constraint
                                     or '')
    if low is not None or high is not None:
        if isinstance(default, float):
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=-math.inf if low is None else float(low),
                                   to_value=math.inf if high is None else float(high))
            ]
        elif isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [
                IntegerRange(from_value=int(low), to_value=int(high), step=1)
            ]
    if choices is not None:
        descriptor.additional_constraints = 'one of ' + ', '.join(choices)
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterValueException, InvalidParameterTypeException) as err:
        raise ParameterError(node.get_name(), name,
                             _expected(default, low, high, choices) + f' ({err})') from None
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(node.get_name(), name, f'expected a finite number, got {value}')
    if isinstance(value, (list, tuple)) and any(
            isinstance(x, float) and not math.isfinite(x) for x in value):
        raise ParameterError(node.get_name(), name, f'expected finite numbers, got {list(value)}')
    if choices is not None and value not in choices:
        raise ParameterError(node.get_name(), name,
                             f'expected one of {list(choices)}, got {value!r}')
    return list(value) if isinstance(value,
                                     (list, tuple)) or type(value).__name__ == 'array' else value


def _expected(default, low, high, choices):
    if choices is not None:
        return f'expected one of {list(choices)}'
    # A parameter declared by type (no default value) names the type: double_array...
    kind = default.name.lower() if isinstance(default, Parameter.Type) else type(default).__name__
    if high is None and low is not None:
        return f'expected a {kind} >= {low}'
    if low is not None or high is not None:
        return f'expected a {kind} in [{low}, {high}]'
    return f'expected a {kind}'


def declare_settings(node, cls, prefix='', keys=None):
    """
    Declare each setting of dataclass ``cls`` as parameter ``<prefix><key>``.

    Declare each setting of dataclass ``cls`` (platoon_ros.core.fields) as parameter
    ``<prefix><key>``, its default, description and range from the field, and return ``{key:
    value}`` (a ``windows`` setting, flat ``[start_0, end_0, ...]`` as a parameter, as a list of
    ``[start, end]`` pairs); ``keys``: only those settings.
    """
    values = {}
    for spec in settings(cls):
        if keys is not None and key(spec) not in keys:
            continue
        name = prefix + key(spec)
        if spec.metadata.get('windows'):
            flat = [float(t) for window in spec.default for t in window]
            edges = declare(
                node, name, flat or Parameter.Type.DOUBLE_ARRAY, spec.metadata['description'] +
                ', flat: [start_0, end_0, start_1, ...]', constraint=range_text(spec)) or []
            if len(edges) % 2:
                raise ParameterError(
                    node.get_name(), name,
                    f'expected pairs [start_0, end_0, start_1, end_1, ...], '
                    f'got {len(edges)} values')
            values[key(spec)] = [[edges[i], edges[i + 1]] for i in range(0, len(edges), 2)]
            continue
        limits = bounds(spec)
        low = limits.get('minimum', limits.get('above'))
        values[key(spec)] = declare(node, name, spec.default, spec.metadata['description'], low,
                                    limits.get('maximum'), spec.metadata.get('choices'),
                                    range_text(spec) if 'above' in limits else None)
    return values


def read_settings(node, cls, prefix='', values=None, keys=None):
    """
    Return the ``cls`` of the parameters :func:`declare_settings` declares, validated.

    The ``cls`` of the parameters :func:`declare_settings` declares (or of ``values``, a mapping of
    some of its keys), validated as the scenario schema validates that section
    (:func:`platoon_ros.core.scenario.dataclass_from_dict`); a bad value raises ParameterError.
    ``keys``: only those settings are parameters, the others keep their defaults.
    """
    values = declare_settings(node, cls, prefix, keys) if values is None else values
    try:
        return dataclass_from_dict(cls, values, node.get_name())
    except ScenarioError as err:  # its field is the key, with the index of a bad entry of a list
        name, bracket, index = err.field.partition('[')
        raise ParameterError(node.get_name(), prefix + name, err.message +
                             (f' (at {bracket}{index})' if bracket else '')) from None


#: The type names of the parameter tables (rcl_interfaces ParameterType -> docs/interfaces.md).
TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: 'bool',
    ParameterType.PARAMETER_INTEGER: 'int',
    ParameterType.PARAMETER_DOUBLE: 'double',
    ParameterType.PARAMETER_STRING: 'string',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'int[]',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'double[]',
    ParameterType.PARAMETER_STRING_ARRAY: 'string[]'
}


#: The parameters rclpy declares on every node.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def parameter_rows(node):
    """
    Return ``(name, type, default, range, description)`` of every parameter, as text.

    ``(name, type, default, range, description)`` of every parameter ``node`` declared (but rclpy's
    own), in declaration order, as text: the value it holds (its default, for a node built without
    overrides; ``unset`` for one declared without), the descriptor's range or constraint.
    """
    rows = []
    for name, parameter in node.get_parameters_by_prefix('').items():  # in declaration order
        if name in RCLPY_PARAMETERS:
            continue
        descriptor = node.describe_parameter(name)
        rows.append((name, TYPE_NAMES[descriptor.type], _text(parameter.value), _range(descriptor),
                     descriptor.description))
    return rows


def _text(value):
    if value is None:
        return 'unset'
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return value or "''"
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, (int,)):
        return str(value)
    return '[' + ', '.join(_text(x) for x in value) + ']'


def _range(descriptor):
    if descriptor.additional_constraints:
        return descriptor.additional_constraints.removeprefix('one of ')
    for ranges in (descriptor.floating_point_range, descriptor.integer_range):
        if ranges:
            low, high = ranges[0].from_value, ranges[0].to_value
            if math.isinf(high):
                return f'>= {low:g}'
            if math.isinf(low):
                return f'<= {high:g}'
            return f'[{low:g}, {high:g}]'
    return ''
