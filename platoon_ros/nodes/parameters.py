"""Declaring node parameters with descriptors, and one error type for bad values.

Each node declares its parameters in one place with :func:`declare` (a description, a type from
the default, a range for numbers) and validates cross-parameter rules right after; a bad value
raises :class:`ParameterError` naming the parameter and what was expected, which the node's
``main`` prints before exiting with status 2.
"""
import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter


class ParameterError(ValueError):
    """A node parameter with a value outside what the node accepts."""

    def __init__(self, node_name, parameter, message):
        self.parameter = parameter
        super().__init__(f'{node_name}: parameter {parameter}: {message}')


def declare(node, name, default, description, low=None, high=None, choices=None):
    """Declare parameter ``name`` with a descriptor and return its value.

    :param default: the default value; its type is the parameter's type (float, int, bool, str,
        or a list of floats); or a ``Parameter.Type`` for a parameter without default (its
        value is then None when unset).
    :param low, high: inclusive range for a float or int parameter (shown by ``ros2 param describe``).
    :param choices: allowed values of a string parameter.
    """
    descriptor = ParameterDescriptor(description=description)
    if low is not None or high is not None:
        if isinstance(default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if low is None else float(low), to_value=math.inf if high is None else float(high))]
        elif isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    if choices is not None:
        descriptor.additional_constraints = f'one of {list(choices)}'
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
    if low is not None or high is not None:
        return f'expected a {kind} in [{low}, {high}]'
    return f'expected a {kind}'
