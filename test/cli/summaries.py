"""Comparing run summaries (platoon_ros.core.metrics.summary) key for key, as JSON gives them."""
import math

#: Largest accepted difference of a number between two summaries of the same run.
TOLERANCE = 1e-9


def differences(expected, actual, tolerance=TOLERANCE):
    """
    Return the keys of ``expected`` whose value ``actual`` does not match.

    The keys of ``expected`` (a summary, its NaN as None or NaN) whose value ``actual`` does not
    match: numbers within ``tolerance``, NaN/None where ``expected`` has NaN/None, lists element by
    element, anything else equal. ``mode`` names the runner and is left out. Returns ``[(key,
    expected value, actual value)]``.
    """
    return [(key, value, actual.get(key, '<missing>')) for key, value in expected.items()
            if key != 'mode' and not _same(value, actual.get(key, '<missing>'), tolerance)]


def _same(expected, actual, tolerance):
    if isinstance(expected, (list, tuple)):
        return isinstance(actual, (list, tuple)) and len(actual) == len(expected) and all(
            _same(e, a, tolerance) for e, a in zip(expected, actual))
    if expected is None or (isinstance(expected, float) and math.isnan(expected)):
        return actual is None or (isinstance(actual, float) and math.isnan(actual))
    if isinstance(expected, bool) or not isinstance(expected, (int, float)):
        return actual == expected
    return isinstance(
        actual,
        (int, float)) and not isinstance(actual, bool) and abs(actual - expected) <= tolerance
