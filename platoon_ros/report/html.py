"""
``index.html`` of ``platoon report --plots DIR``.

The plots and the numbers of a recorded run on one plain HTML page (no script), images referenced
by paths relative to the page.
"""
import html
import math
from pathlib import Path

#: Summary rows of the page: (key of platoon_ros.core.metrics.summary, label with unit).
SUMMARY_ROWS = (
    ('scenario', 'scenario'),
    ('mode', 'mode'),
    ('vehicles', 'vehicles (leader included)'),
    ('duration_s', 'duration (s)'),
    ('theta_s', 'theta (s)'),
    ('collision', 'collision'),
    ('collision_time_s', 'collision time (s)'),
    ('collision_follower', 'collision follower'),
    ('min_gap_m', 'min gap (m)'),
    ('min_gaps_m', 'min gap per follower (m)'),
    ('min_regulated_gap_m', 'min regulated gap (m)'),
    ('final_gaps_m', 'final gaps (m)'),
    ('final_regulated_gaps_m', 'final regulated gaps (m)'),
    ('equilibrium_gap_m', 'equilibrium gap (m)'),
    ('final_rel_speeds_mps', 'final relative speeds (m/s)'),
    ('final_speeds_mps', 'final speeds (m/s)'),
    ('max_abs_rel_speed_mps', 'max |relative speed| (m/s)'),
    ('saturated', 'saturated vehicles'),
)
#: Per-follower columns: (key of platoon_ros.core.metrics.follower_metrics, header with unit).
FOLLOWER_COLUMNS = (
    ('spacing_error_rms_m', 'spacing error RMS (m)'),
    ('spacing_error_max_m', 'spacing error max (m)'),
    ('rel_speed_rms_mps', 'rel. speed RMS (m/s)'),
    ('rel_speed_max_mps', 'rel. speed max (m/s)'),
    ('local_control_rms_mps2', 'u<sup>l</sup> RMS (m/s<sup>2</sup>)'),
    ('local_control_max_mps2', 'u<sup>l</sup> max (m/s<sup>2</sup>)'),
    ('spacing_error_l2', 'e L2 norm (m s<sup>1/2</sup>)'),
    ('spacing_error_peak_m', 'e peak (m)'),
    ('string_gain_l2', 'string gain L2'),
    ('string_gain_peak', 'string gain peak'),
    ('lyapunov_bound_violations', 'Lyapunov-bound violations (samples)'),
)
#: Per-link columns: (key of a link entry of platoon report, header with unit).
LINK_COLUMNS = (
    ('link', 'link'),
    ('controls_sent', 'controls sent'),
    ('controls_received', 'received'),
    ('controls_altered', 'altered'),
    ('status_stamp_s', 'relay status at (s)'),
    ('status_level', 'level'),
    ('delivered', 'delivered'),
    ('dropped', 'dropped'),
    ('late', 'late'),
    ('delay_mean_s', 'delay mean (s)'),
    ('delay_p50_s', 'p50 (s)'),
    ('delay_p99_s', 'p99 (s)'),
    ('delay_max_s', 'max (s)'),
)
_STYLE = (
    'body{font-family:sans-serif;margin:2em;max-width:75em}'
    'table{border-collapse:collapse;margin:1em 0}'
    'td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}th{background:#eee}'
    'td:first-child,th:first-child{text-align:left}.warning{color:#a00;font-weight:bold}'
    'img{max-width:100%}'
)


def write_index(report, images, out_dir):
    """
    Write ``out_dir/index.html`` for a report of ``platoon report`` and return its path.

    :param report: the report dict (summary keys, ``followers``, ``links``, ``topics``,
        ``warnings``).
    :param images: PNG files to show, referenced relative to ``out_dir``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = html.escape(str(report['scenario']))
    parts = [
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{name}: platoon '
        'report</title>'
        f'<style>{_STYLE}</style></head><body>', f'<h1>{name}: platoon report</h1>',
        f'<p>From the bag <code>{html.escape(report["bag"])}</code>: {report["messages"]} '
        f'messages on {len(report["topics"])} topics.</p>'
    ]
    parts += [f'<p class="warning">{html.escape(w)}</p>' for w in report['warnings']]
    parts.append('<h2>Summary</h2>')
    parts.append(
        _table(['', 'value'], [[label, _cell(report[key])] for key, label in SUMMARY_ROWS]))
    followers = report['followers']
    count = len(followers['spacing_error_rms_m'])
    rows = []
    for i in range(count):
        row = [str(i + 1)]
        for key, _ in FOLLOWER_COLUMNS:
            values = followers[key]
            offset = count - len(values)  # string gains start at follower 2
            row.append(_cell(values[i - offset]) if i >= offset else '')
        rows.append(row)
    parts.append('<h2>Followers</h2>')
    parts.append(
        "<p>Spacing error e = regulated gap - equilibrium gap; string gains: each follower's "
        "norm of e over its predecessor's (at most 1: string stable in that norm).</p>")
    parts.append(
        _table(['follower'] + [header for _, header in FOLLOWER_COLUMNS], rows,
               escape_header=False))
    parts.append(
        '<p>Head-to-tail ratio (last follower over the first): L2 '
        f'{_cell(followers["head_to_tail_l2"])}, '
        f'peak {_cell(followers["head_to_tail_peak"])}.</p>')
    parts.append('<h2>Links</h2>')
    parts.append(
        _table([header for _, header in LINK_COLUMNS],
               [[_cell(link[key]) for key, _ in LINK_COLUMNS] for link in report['links']]))
    parts.append('<h2>Plots</h2>')
    for image in images:
        relative = Path(image).resolve().relative_to(out_dir.resolve()).as_posix()
        parts.append(
            f'<p><img src="{html.escape(relative)}" alt="{html.escape(Path(image).stem)}"></p>')
    parts.append('<h2>Topics</h2>')
    parts.append(
        _table(['topic', 'type', 'messages'],
               [[name, info['type'], str(info['messages'])]
                for name, info in report['topics'].items()]))
    parts.append('</body></html>\n')
    path = out_dir / 'index.html'
    path.write_text('\n'.join(parts), encoding='utf-8')
    return path


def _table(headers, rows, escape_header=True):
    head = ''.join(f'<th>{html.escape(h) if escape_header else h}</th>' for h in headers)
    body = ''.join('<tr>' + ''.join(f'<td>{html.escape(str(c))}</td>' for c in row) + '</tr>'
                   for row in rows)
    return f'<table><tr>{head}</tr>{body}</table>'


def _cell(value):
    """
    Return a value as the page shows it.

    Floats with 6 significant digits, lists joined, None as '-'.
    """
    if value is None:
        return '-'
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else f'{value:.6g}'
    if isinstance(value, (list, tuple)):
        return ', '.join(_cell(v) for v in value) or 'none'
    return str(value)
