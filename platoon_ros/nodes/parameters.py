"""Declaring node parameters with descriptors, and one error type for bad values.

Each node declares its parameters in one place with :func:`declare` (a description, a type from
the default, a range for numbers) and validates cross-parameter rules right after; a bad value
raises :class:`ParameterError` naming the parameter and what was expected, which the node's
``main`` prints before exiting with status 2. The settings of core's dataclasses (platoon_ros.core.fields)
are declared from their fields by :func:`declare_settings` and built, checked by the scenario schema's
own code, by :func:`read_settings`: their names, defaults, descriptions and ranges are written once,
in core.
"""
import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from platoon_ros.core.fields import bounds, key, range_text, settings
from platoon_ros.core.scenario import ScenarioError, dataclass_from_dict


class ParameterError(ValueError):
    """A node parameter with a value outside what the node accepts."""

    def __init__(self, node_name, parameter, message):
        self.parameter = parameter
        super().__init__(f'{node_name}: parameter {parameter}: {message}')


def declare(node, name, default, description, low=None, high=None, choices=None, constraint=None):
    """Declare parameter ``name`` with a descriptor and return its value.

    :param default: the default value; its type is the parameter's type (float, int, bool, str,
        or a list of floats); or a ``Parameter.Type`` for a parameter without default (its
        value is then None when unset).
    :param low, high: inclusive range for a float or int parameter (shown by ``ros2 param describe``).
    :param choices: allowed values of a string parameter.
    :param constraint: the range in words (``> 0``) where ``low`` and ``high`` cannot say it all;
        checked by the caller.
    """
    descriptor = ParameterDescriptor(description=description, additional_constraints=constraint or '')
    if low is not None or high is not None:
        if isinstance(default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if low is None else float(low), to_value=math.inf if high is None else float(high))]
        elif isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    if choices is not None:
        descriptor.additional_constraints = 'one of ' + ', '.join(choices)
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterValueException, InvalidParameterTypeException) as err:
        raise ParameterError(node.get_name(), name, _expected(default, low, high, choices) + f' ({err})') from None
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(node.get_name(), name, f'expected a finite number, got {value}')
    if isinstance(value, (list, tuple)) and any(isinstance(x, float) and not math.isfinite(x) for x in value):
        raise ParameterError(node.get_name(), name, f'expected finite numbers, got {list(value)}')
    if choices is not None and value not in choices:
        raise ParameterError(node.get_name(), name, f'expected one of {list(choices)}, got {value!r}')
    return list(value) if isinstance(value, (list, tuple)) or type(value).__name__ == 'array' else value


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


def declare_settings(node, cls, prefix=''):
    """Declare each setting of dataclass ``cls`` (platoon_ros.core.fields) as parameter
    ``<prefix><key>``, its default, description and range from the field, and return
    ``{key: value}`` (a ``windows`` setting, flat ``[start_0, end_0, ...]`` as a parameter, as a list
    of ``[start, end]`` pairs)."""
    values = {}
    for spec in settings(cls):
        name = prefix + key(spec)
        if spec.metadata.get('windows'):
            flat = [float(t) for window in spec.default for t in window]
            edges = declare(node, name, flat or Parameter.Type.DOUBLE_ARRAY,
                            spec.metadata['description'] + ', flat: [start_0, end_0, start_1, ...]',
                            constraint=range_text(spec)) or []
            if len(edges) % 2:
                raise ParameterError(node.get_name(), name, f'expected pairs [start_0, end_0, start_1, end_1, ...], '
                                                           f'got {len(edges)} values')
            values[key(spec)] = [[edges[i], edges[i + 1]] for i in range(0, len(edges), 2)]
            continue
        limits = bounds(spec)
        low = limits.get('minimum', limits.get('above'))
        values[key(spec)] = declare(node, name, spec.default, spec.metadata['description'], low,
                                    limits.get('maximum'), spec.metadata.get('choices'),
                                    range_text(spec) if 'above' in limits else None)
    return values


def read_settings(node, cls, prefix='', values=None):
    """The ``cls`` of the parameters :func:`declare_settings` declares (or of ``values``, a mapping
    of some of its keys), validated as the scenario schema validates that section
    (:func:`platoon_ros.core.scenario.dataclass_from_dict`); a bad value raises ParameterError."""
    values = declare_settings(node, cls, prefix) if values is None else values
    try:
        return dataclass_from_dict(cls, values, node.get_name())
    except ScenarioError as err:  # its field is the key, with the index of a bad entry of a list
        name, bracket, index = err.field.partition('[')
        raise ParameterError(node.get_name(), prefix + name,
                             err.message + (f' (at {bracket}{index})' if bracket else '')) from None

