"""
The platoon as a 3D scene for RViz and Foxglove: a box per vehicle, coloured by its state.

The plant node publishes the scene as a visualization_msgs/MarkerArray
(platoon_ros.nodes.plant, on platoon_ros.nodes.interfaces.MARKERS); this module is the rule:
where each box is, its size, its colour and its label, in the road frame (x along the road,
the vehicles' positions y; z up; m).

A vehicle's state, in this order of precedence:

``outside``
    outside the lane (platoon_ros.core.lane: left, or not merged yet).
``braked``
    the realtime plant's watchdog applies the fail-safe control to it (platoon_ros.core.watchdog).
``leading``, ``cooperative``, ``holding``, ``autonomous``
    the mode on the vehicle's last ``platoon/vehicle_<k>`` status on /diagnostics
    (platoon_ros.core.law).
``unknown``
    no status of the vehicle yet.
"""
import re
from typing import NamedTuple

from platoon_ros.core.health import VEHICLE_STATUS
from platoon_ros.core.law import AUTONOMOUS, COOPERATIVE, HOLDING, LEADING

OUTSIDE, BRAKED, UNKNOWN = 'outside', 'braked', 'unknown'
#: Colour (red, green, blue, alpha; 0..1) of each state.
STATE_COLOURS = {
    LEADING: (0.12, 0.47, 0.71, 1.0),       # blue
    COOPERATIVE: (0.17, 0.63, 0.17, 1.0),   # green
    HOLDING: (1.0, 0.6, 0.0, 1.0),          # amber
    AUTONOMOUS: (0.84, 0.15, 0.16, 1.0),    # red
    BRAKED: (0.58, 0.0, 0.83, 1.0),         # violet
    OUTSIDE: (0.6, 0.6, 0.6, 0.35),         # translucent grey
    UNKNOWN: (0.85, 0.85, 0.85, 1.0),       # light grey
}
#: A box's size (m): length along the road, width, height. The model's vehicles are points; the
#: box ends at the vehicle's position (its front) and is shorter than the smallest initial gap of
#: the shipped scenarios (2 m), so boxes touch only when a gap nearly closes.
BOX_M = (1.5, 1.0, 0.8)
#: Height (m) of a vehicle's label above the road.
LABEL_HEIGHT_M = 1.6
_VEHICLE_STATUS = re.compile('^' + re.escape(VEHICLE_STATUS).replace(r'\{k\}', r'(\d+)') + '$')


class VehicleBox(NamedTuple):
    """
    One vehicle in the scene.

    :param vehicle: its index (0 the leader).
    :param centre_m: the box's centre (x, y, z) in the road frame (m).
    :param colour: (red, green, blue, alpha) of its state.
    :param label: ``vehicle_<k>: <state>``, shown above the box.
    :param label_m: where the label goes (x, y, z) (m).
    """

    vehicle: int
    centre_m: tuple
    colour: tuple
    label: str
    label_m: tuple


def status_mode(name, values):
    """
    ``(k, mode)`` of a /diagnostics status of vehicle k that says its mode, else None.

    :param name: the status name (``platoon/vehicle_<k>``).
    :param values: its key/value pairs (str -> str).
    """
    match = _VEHICLE_STATUS.match(name)
    if match is None or values.get('mode') not in STATE_COLOURS:
        return None
    return int(match.group(1)), values['mode']


def vehicle_states(modes, in_lane, braked):
    """
    Each vehicle's state (module docstring).

    :param modes: vehicle -> its mode from its last status (vehicles without one are left out).
    :param in_lane: per vehicle, whether it is in the lane.
    :param braked: per vehicle, whether the watchdog brakes it.
    """
    return [OUTSIDE if not inside else BRAKED if brake else modes.get(k, UNKNOWN)
            for k, (inside, brake) in enumerate(zip(in_lane, braked))]


def scene(positions_m, states):
    """Return the boxes of the vehicles at ``positions_m`` (m, leader first) in ``states``."""
    length, _, height = BOX_M
    return [VehicleBox(k, (float(y) - length / 2, 0.0, height / 2), STATE_COLOURS[state],
                       f'vehicle_{k}: {state}', (float(y) - length / 2, 0.0, LABEL_HEIGHT_M))
            for k, (y, state) in enumerate(zip(positions_m, states))]
