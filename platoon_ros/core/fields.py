"""
Fields declared once: a dataclass field with its description (unit included) and its range.

A settings dataclass of core (the leader profile, the link, the gains of every law, the actuator
limits, the sensor noise, the plant's integration) declares each field with :func:`setting`; the
scenario schema (:func:`platoon_ros.core.scenario.dataclass_from_dict`), the node parameters
(:func:`platoon_ros.nodes.parameters.declare_settings`), the node plan
(platoon_ros.graph.plan) and the parameter tables of docs/interfaces.md are derived from it.

Metadata keys: ``description`` (what, and in which unit), ``minimum`` / ``maximum`` (inclusive
bounds), ``above`` (an exclusive lower bound), ``choices`` (allowed strings) and ``windows``
(a tuple of ``(start_s, end_s)`` pairs, a flat list of edges as a node parameter) and ``key``
(the name in a scenario section and as a parameter, when not the field's).
"""
import dataclasses

BOUNDS = ('minimum', 'above', 'maximum')


def setting(default, description, *, minimum=None, above=None, maximum=None, choices=None,
            windows=False, name=None):
    """
    Return a dataclass field with its description and range (module docstring); ``name``.

    Its key in the scenario and as a parameter, when not the field's name.
    """
    metadata = {
        'description': description,
        'minimum': minimum,
        'above': above,
        'maximum': maximum,
        'choices': None if choices is None else tuple(choices),
        'windows': windows or None,
        'key': name
    }
    return dataclasses.field(default=default, metadata={
        k: v
        for k, v in metadata.items() if v is not None
    })


def settings(cls):
    """
    Return the fields of dataclass ``cls`` declared with :func:`setting`.

    In declaration order.
    """
    return [f for f in dataclasses.fields(cls) if 'description' in f.metadata]


def key(f):
    """Field ``f``'s key in a scenario section and as a node parameter."""
    return f.metadata.get('key', f.name)


def bounds(f):
    """
    Return the numeric bounds of field ``f``.

    ``{'minimum': ..., 'above': ..., 'maximum': ...}``, those set.
    """
    return {key: f.metadata[key] for key in BOUNDS if key in f.metadata}


def range_text(f):
    """
    Field ``f``'s range as docs/interfaces.md writes it.

    ``[0, 1]``, ``> 0``, ``>= 1``, a list of choices, or empty.
    """
    if 'choices' in f.metadata:
        return ', '.join(f.metadata['choices'])
    if 'windows' in f.metadata:
        return 'pairs, 0 <= start < end'
    low = f.metadata.get('minimum')
    above = f.metadata.get('above')
    high = f.metadata.get('maximum')
    if low is not None and high is not None:
        return f'[{low:g}, {high:g}]'
    if above is not None and high is not None:
        return f'({above:g}, {high:g}]'
    if above is not None:
        return f'> {above:g}'
    if low is not None:
        return f'>= {low:g}'
    if high is not None:
        return f'<= {high:g}'
    return ''
