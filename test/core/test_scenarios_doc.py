"""
docs/scenarios.md's field table against the settings dataclasses the schema reads.

Every setting has a row, and the row's default is the dataclass's.
"""
from pathlib import Path
import re

from platoon_ros.core.baselines import GAIN_SECTIONS
from platoon_ros.core.controller import ControlTerms, FollowerGains
from platoon_ros.core.delay import LinkConfig
from platoon_ros.core.fields import key, settings
from platoon_ros.core.follower import FollowerOptions
from platoon_ros.core.leader import LeaderProfile
from platoon_ros.core.plant import ActuatorLimits
from platoon_ros.core.scenario import LEADER_COMMON, PlantSettings
from platoon_ros.core.sensors import SensorNoise

DOC = Path(__file__).resolve().parents[2] / 'docs' / 'scenarios.md'

#: The scenario sections the schema reads into settings dataclasses (core/scenario.py).
SECTIONS = (('limits', (ActuatorLimits,)), ('sensors', (SensorNoise,)),
            ('follower', (FollowerGains, ControlTerms, FollowerOptions)), ('links', (LinkConfig,)),
            *((f'controller.{law}', (gains,)) for law, gains in GAIN_SECTIONS.items()))
#: Defaults the schema sets besides the dataclass's (core/scenario.py): the doc says which.
SCENARIO_DEFAULTS = {
    'follower.beta': 'required',
    'links.delay_s': 'theta_s',
    'leader.profile': 'required',
    'follower.detector_speed_std_mps': 'sensors'
}


def scenario_settings():
    """``{dotted scenario field: dataclasses.Field}`` of every setting the schema reads."""
    fields = {f'{section}.{key(spec)}': spec for section, classes in SECTIONS for cls in classes
              for spec in settings(cls)}
    fields.update({
        f'leader.{key(spec)}': spec
        for spec in settings(LeaderProfile) if key(spec) in LEADER_COMMON
    })
    # PlantSettings: actuation_lag_s in the plant section, the others at the top level.
    fields.update({('plant.' if spec.name == 'actuation_lag_s' else '') + key(spec): spec
                   for spec in settings(PlantSettings)})
    return fields


def documented_defaults(text):
    """
    ``{dotted field: default cell}`` of the doc's field table.

    A row naming several fields (```a.x`, `.y```) gives each its own entry of the comma-separated
    defaults, or the one for all.
    """
    rows = {}
    for line in text.splitlines():
        match = re.match(r'\| (`[^|]+`) \| ([^|]*) \|', line)
        if not match:
            continue
        names = re.findall(r'`([^`]+)`', match.group(1))
        section = names[0].rpartition('.')[0]
        names = [section + name if name.startswith('.') else name for name in names]
        cells = [cell.strip() for cell in match.group(2).split(', ')]
        if len(cells) == 1:
            cells *= len(names)
        rows.update(zip(names, cells))
    return rows


def same(cell, default):
    if isinstance(default, bool):
        return cell == str(default).lower()
    if isinstance(default, (int, float)):
        return re.fullmatch(r'-?[0-9.e+-]+', cell) is not None and float(cell) == default
    if isinstance(default, tuple):
        return cell == '[]' and default == ()
    return cell == default


def test_every_setting_has_a_row_with_its_default():
    rows = documented_defaults(DOC.read_text())
    for name, spec in scenario_settings().items():
        assert name in rows, f'docs/scenarios.md: no row for {name}'
        expected = SCENARIO_DEFAULTS.get(name)
        if expected is not None:
            assert rows[name] == expected, name
        else:
            assert same(rows[name], spec.default), (name, rows[name], spec.default)


def test_the_check_reads_a_wrong_default():
    rows = documented_defaults('| `limits.u_min_mps2`, `.u_max_mps2` | -1000, 999 | x |\n')
    limits = scenario_settings()
    assert same(rows['limits.u_min_mps2'], limits['limits.u_min_mps2'].default)
    assert not same(rows['limits.u_max_mps2'], limits['limits.u_max_mps2'].default)
