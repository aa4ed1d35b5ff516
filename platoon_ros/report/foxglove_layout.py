"""
Write the Foxglove layout of a platoon bag or live run: config/foxglove_layout.json.

Four plots against the messages' header stamps (the sample times: sim time in lockstep) and two
views: the gaps ``/vehicle_<k>/gap`` (``range``, m), the relative speeds ``/vehicle_<k>/gap_rate``
(``twist.linear.x``, m/s) of followers 1..n, the controls ``/vehicle_<k>/control``
(``accel.linear.x``, m/s^2) of every vehicle, the 3D scene ``/plant/markers`` (the plant's boxes,
platoon_ros.core.scene) and the /diagnostics summary. Topics and fields are those of
platoon_ros.nodes.interfaces; six vehicles, as every shipped scenario (a bag with fewer leaves
those series empty).

``python -m platoon_ros.report.foxglove_layout [--check] [FILE]`` writes the layout (default:
config/foxglove_layout.json of this checkout); with ``--check`` it writes nothing and exits 1 if
the file is not current (test/report/test_foxglove_layout.py checks the same). In Foxglove:
Layouts, Import from file.
"""
import argparse
import json
from pathlib import Path
import sys

from platoon_ros.nodes import interfaces as ifc

LAYOUT = Path(__file__).resolve().parents[2] / 'config' / 'foxglove_layout.json'
#: Vehicles of the layout, leader included.
VEHICLES = 6


def _plot(title, topics_fields, label):
    """Return a Plot panel of ``(topic, field path)`` series against their header stamps."""
    return {'title': title, 'paths': [
        {'value': f'{topic}.{field}', 'enabled': True, 'timestampMethod': 'headerStamp',
         'label': label.format(k=k)} for k, (topic, field) in topics_fields],
        'showLegend': True, 'legendDisplay': 'floating', 'showXAxisLabels': True,
        'showYAxisLabels': True, 'isSynced': True, 'xAxisVal': 'timestamp'}


def layout(vehicles=VEHICLES):
    """Return the layout as a dict (Foxglove's layout file format)."""
    followers = range(1, vehicles)
    ns = ifc.vehicle_namespace
    panels = {
        'Plot!gaps': _plot('gaps z_k (m)', [(k, (f'{ns(k)}/{ifc.GAP}', 'range'))
                                            for k in followers], 'follower {k}'),
        'Plot!relative_speeds': _plot(
            'relative speeds z_k^v (m/s)',
            [(k, (f'{ns(k)}/{ifc.GAP_RATE}', 'twist.linear.x')) for k in followers],
            'follower {k}'),
        'Plot!controls': _plot(
            'controls u_k (m/s^2)',
            [(k, (f'{ns(k)}/{ifc.CONTROL}', 'accel.linear.x')) for k in range(vehicles)],
            'vehicle {k}'),
        '3D!scene': {'followMode': 'follow-none', 'followTf': ifc.MARKER_FRAME,
                     'topics': {ifc.MARKERS: {'visible': True}}, 'layers': {},
                     'cameraState': {'distance': 60, 'perspective': True, 'phi': 60,
                                     'thetaOffset': 90, 'targetOffset': [0, 0, 0],
                                     'target': [0, 0, 0], 'targetOrientation': [0, 0, 0, 1],
                                     'fovy': 45, 'near': 0.5, 'far': 5000}},
        'DiagnosticSummary!diagnostics': {'topicToRender': ifc.DIAGNOSTICS, 'pinnedIds': [],
                                          'hardwareIdFilter': '', 'sortByLevel': True},
    }
    mosaic = {'direction': 'row', 'splitPercentage': 60,
              'first': {'direction': 'column', 'first': 'Plot!gaps',
                        'second': {'direction': 'column', 'first': 'Plot!relative_speeds',
                                   'second': 'Plot!controls'},
                        'splitPercentage': 34},
              'second': {'direction': 'column', 'first': '3D!scene',
                         'second': 'DiagnosticSummary!diagnostics'}}
    return {'configById': panels, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1}, 'layout': mosaic}


def render(vehicles=VEHICLES):
    """Return the layout file's text."""
    return json.dumps(layout(vehicles), indent=2) + '\n'


def main(argv=None):
    """Write the layout or, with ``--check``, exit 1 if the file is not current."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--check', action='store_true', help='exit 1 if FILE is not current')
    parser.add_argument('file', nargs='?', default=str(LAYOUT), help='the layout file')
    args = parser.parse_args(argv)
    path = Path(args.file)
    text = render()
    if args.check:
        if not path.is_file() or path.read_text() != text:
            print(f'{path}: not current; run python -m platoon_ros.report.foxglove_layout',
                  file=sys.stderr)
            return 1
        return 0
    path.write_text(text)
    print(f'layout: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
