"""
Write ``index.html`` of ``platoon report --plots DIR``.

The page shows the plots and the numbers of a recorded run on one plain HTML page (no script),
images referenced by paths relative to the page. Every number comes with what it means: the
columns' explanations are in the tables below (FOLLOWER_COLUMNS, LINK_COLUMNS), the thresholds
(string stable, rounding) are those of platoon_ros.core.metrics.
"""
import html
import math
from pathlib import Path

from platoon_ros.core.metrics import ERROR_FLOOR_M, string_stable, STRING_STABLE_GAIN

#: Summary rows of the page: (key of platoon_ros.core.metrics.summary, label with unit).
SUMMARY_ROWS = (
    ('scenario', 'scenario'), ('mode', 'mode'), ('vehicles', 'vehicles (leader included)'),
    ('duration_s', 'duration (s)'), ('theta_s', 'theta (s)'), ('collision', 'collision'),
    ('collision_time_s', 'collision time (s)'), ('collision_follower', 'collision follower'),
    ('min_gap_m', 'min gap (m)'), ('min_gaps_m', 'min gap per follower (m)'),
    ('min_regulated_gap_m', 'min regulated gap (m)'), ('final_gaps_m', 'final gaps (m)'),
    ('final_regulated_gaps_m', 'final regulated gaps (m)'),
    ('equilibrium_gap_m', 'equilibrium gap (m)'),
    ('final_rel_speeds_mps', 'final relative speeds (m/s)'),
    ('final_speeds_mps', 'final speeds (m/s)'),
    ('max_abs_rel_speed_mps', 'max |relative speed| (m/s)'), ('saturated', 'saturated vehicles'),
)
#: Per-follower columns: (key of platoon_ros.core.metrics.follower_metrics, header with unit,
#: what it means).
FOLLOWER_COLUMNS = (
    ('spacing_error_rms_m', 'e RMS (m)',
     'spacing error e = regulated gap - equilibrium gap, root mean square over the run'),
    ('spacing_error_max_m', 'e max (m)', 'the largest |e|'),
    ('rel_speed_rms_mps', 'z<sub>v</sub> RMS (m/s)',
     'relative speed z<sub>v</sub> = v<sub>k-1</sub> - v<sub>k</sub>, root mean square'),
    ('rel_speed_max_mps', 'z<sub>v</sub> max (m/s)', 'the largest |z<sub>v</sub>|'),
    ('local_control_rms_mps2', 'u<sup>l</sup> RMS (m/s<sup>2</sup>)',
     'the local control u<sup>l</sup><sub>k</sub> of the law, root mean square'),
    ('local_control_max_mps2', 'u<sup>l</sup> max (m/s<sup>2</sup>)',
     'the largest |u<sup>l</sup><sub>k</sub>|'),
    ('spacing_error_l2', 'e L2 (m s<sup>1/2</sup>)',
     'L2 norm of e: the square root of the integral of e<sup>2</sup> over the run'),
    ('spacing_error_peak_m', 'e peak (m)', 'peak norm of e: max |e|'),
    ('string_gain_l2', 'string gain L2', None),  # explained by _gains_text
    ('string_gain_peak', 'string gain peak', None),
    ('lyapunov_bound_violations', 'Lyapunov-bound violations (samples)', None),  # _lyapunov_text
    ('lyapunov_violations_in_history', 'of them in t &lt; theta', None),
    ('lyapunov_last_violation_s', 'last at (s)', None),
)
#: Per-link columns: (key of a link entry of platoon report, header with unit, what it means).
LINK_COLUMNS = (
    ('link', 'link', 'the relay from vehicle k-1 (the lane predecessor) to follower k'),
    ('controls_sent', 'controls sent',
     'controls the predecessor published, one a control period (from the bag)'),
    ('controls_received', 'arrived',
     "of those, the ones recorded on follower k's predecessor_control, after the relay"),
    ('controls_on_their_way', 'on their way at the end',
     "sent in the last theta seconds: follower k would use them only after the run's last "
     'sample, and the relay, delaying them by theta, still held them when the run ended'),
    ('controls_missing', 'lost or late',
     "not arrived although follower k needed them during the run: dropped by the link's faults "
     '(loss, outages) or later than the end; the follower then held the last one or drove '
     'autonomously'),
    ('controls_altered', 'altered', 'arrived with another value than sent (expected 0)'),
    ('status_stamp_s', 'relay status at (s)', "run time of the relay's last /diagnostics status"),
    ('status_level', 'level', 'its level: 0 OK, 1 WARN, 2 ERROR'),
    ('delivered', 'delivered', 'messages the relay delivered, as it counts them'),
    ('dropped', 'dropped', 'messages its link model dropped'),
    ('late', 'late', 'messages it delivered after their due time'),
    ('delay_mean_s', 'delay mean (s)', 'achieved delays: mean'),
    ('delay_p50_s', 'p50 (s)', 'median'), ('delay_p99_s', 'p99 (s)', '99th percentile'),
    ('delay_max_s', 'max (s)', 'largest'),
)
#: What the residual plot (platoon_ros.report.plots.plot_residuals) shows, under it.
RESIDUAL_CAPTION = (
    "<figcaption>The own-sensor check of u<sub>k-1</sub> (docs/attacks.md): each follower's "
    '|residual| r, the mean over its window of what the predecessor did minus what its control '
    'says it did, and the threshold (m/s<sup>2</sup>, log scale); a detection (triangle) where '
    "r passes the threshold, an attack on the follower's link shaded. Replayed from the bag by "
    "the follower's own law, exact for a lockstep run.</figcaption>")
_STYLE = ('body{font-family:sans-serif;margin:2em;max-width:75em}'
          'table{border-collapse:collapse;margin:1em 0}'
          'td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}th{background:#eee}'
          'td:first-child,th:first-child{text-align:left}.warning{color:#a00;font-weight:bold}'
          'td.unstable{background:#fdd;color:#a00;font-weight:bold;white-space:nowrap}'
          'dt{font-weight:bold;margin-top:.4em}img{max-width:100%}figure{margin:1em 0}')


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
    parts = [f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
             f'<title>{name}: platoon report</title><style>{_STYLE}</style></head><body>',
             f'<h1>{name}: platoon report</h1>',
             f'<p>From the bag <code>{html.escape(report["bag"])}</code>: {report["messages"]} '
             f'messages on {len(report["topics"])} topics.</p>']
    parts += [f'<p class="warning">{html.escape(w)}</p>' for w in report['warnings']]
    parts.append('<h2>Summary</h2>')
    parts.append(_table(['', 'value'], [[html.escape(label), _cell(report[key])]
                                        for key, label in SUMMARY_ROWS]))
    parts += _followers(report['followers'], report['theta_s'])
    parts += _links(report['links'])
    parts.append('<h2>Plots</h2>')
    for image in images:
        relative = Path(image).resolve().relative_to(out_dir.resolve()).as_posix()
        caption = RESIDUAL_CAPTION if Path(image).stem.endswith('_residuals') else ''
        parts.append(f'<figure><img src="{html.escape(relative)}" '
                     f'alt="{html.escape(Path(image).stem)}">{caption}</figure>')
    parts.append('<h2>Topics</h2>')
    parts.append(_table(['topic', 'type', 'messages'],
                        [[html.escape(topic), html.escape(info['type']), str(info['messages'])]
                         for topic, info in report['topics'].items()]))
    parts.append('</body></html>\n')
    path = out_dir / 'index.html'
    path.write_text('\n'.join(parts), encoding='utf-8')
    return path


def _followers(followers, theta_s):
    """Return the followers' table and what its numbers mean."""
    count = len(followers['spacing_error_rms_m'])
    gains = {'string_gain_l2', 'string_gain_peak'}
    rows = []
    for i in range(count):
        row = [str(i + 1)]
        for key, _, _ in FOLLOWER_COLUMNS:
            values = followers[key]
            offset = count - len(values)  # string gains start at follower 2
            if i < offset:
                row.append('')
            elif key in gains and not string_stable(values[i - offset]) \
                    and values[i - offset] is not None and math.isfinite(values[i - offset]):
                row.append(('unstable', _cell(values[i - offset]) + ' &gt; '
                            f'{STRING_STABLE_GAIN:g}'))
            else:
                row.append(_cell(values[i - offset]))
        rows.append(row)
    parts = ['<h2>Followers</h2>',
             _table(['follower'] + [header for _, header, _ in FOLLOWER_COLUMNS], rows),
             f"<p>Head-to-tail ratio (the last follower's norm of e over the first's): "
             f'L2 {_cell(followers["head_to_tail_l2"])}, '
             f'peak {_cell(followers["head_to_tail_peak"])}.</p>',
             '<dl>']
    for _, header, meaning in FOLLOWER_COLUMNS:
        if meaning is not None:
            parts.append(f'<dt>{header}</dt><dd>{meaning}.</dd>')
    parts.append(f'<dt>string gain L2, peak</dt><dd>{_gains_text(followers)}</dd>')
    parts.append(f'<dt>Lyapunov-bound violations</dt><dd>{_lyapunov_text(followers, theta_s)}'
                 '</dd></dl>')
    return parts


def _gains_text(followers):
    """Return what the string gains mean, and which followers they flag."""
    text = (f"follower k's norm of e over its predecessor's (follower 1 has none: the leader "
            f'has no spacing error). At most {STRING_STABLE_GAIN:g} for every follower: the '
            f'string is string stable in that norm, errors do not grow along it. Above '
            f'{STRING_STABLE_GAIN:g} (red, however little): that follower amplifies its '
            f"predecessor's error, the string is not string stable in that norm. '-' where "
            f"the predecessor's peak error is below {ERROR_FLOOR_M:g} m: rounding, no signal "
            f'to compare with.')
    for key, norm in (('string_gain_l2', 'L2'), ('string_gain_peak', 'peak')):
        values = followers[key]
        above = [f'{k} ({g:.6g})' for k, g in enumerate(values, start=2)
                 if g is not None and math.isfinite(g) and not string_stable(g)]
        known = [g for g in values if g is not None and math.isfinite(g)]
        if above:
            verdict = f'<b>not string stable</b>: followers {", ".join(above)}'
        elif known:
            verdict = f'string stable: every gain at most {STRING_STABLE_GAIN:g}'
        else:
            verdict = 'no gain known'
        text += f' In the {norm} norm this run is {verdict}.'
    return text


def _lyapunov_text(followers, theta_s):
    """Return what the Lyapunov-bound violations are, and why this run has them."""
    total = sum(followers['lyapunov_bound_violations'])
    history = sum(followers['lyapunov_violations_in_history'])
    last = [t for t in followers['lyapunov_last_violation_s'] if t is not None]
    text = ('samples where the rate of L<sub>k</sub> = V(z) + z<sub>v</sub><sup>2</sup>/2, '
            "measured as its difference over one control period, exceeds Theorem 1's bound "
            '(alpha<sub>k-1</sub> - beta<sub>k</sub>) z<sub>v</sub><sup>2</sup> (Lemma 1, '
            'corrected as in docs/experiments.md). The bound is that of the continuous-time, '
            'delay-free loop; this run is sampled, its controls held over each period, so the '
            'count is not zero where the two part: the first period and a few of the first '
            'transient (the gaps start far from equilibrium and L<sub>k</sub> falls fastest)')
    if theta_s > 0:
        text += (f', and every period of the first theta = {theta_s:g} s, where the regulated '
                 f'gap y<sub>k-1</sub>(t - theta) - y<sub>k</sub>(t) still uses the history '
                 f'before t = 0 (frozen: a position held while its speed is not zero) instead '
                 f'of a trajectory')
    text += ('. Later in a run they come from what Lemma 1 leaves out: a held or autonomous '
             'predecessor control, actuator saturation, sensor noise, a lane event')
    text += f'. Here: {total} samples'
    if total:
        text += (f', {history} of them in t &lt; theta, the last at {max(last):.6g} s; along the '
                 f'rest of the run L<sub>k</sub> keeps within its bound')
    return text + '.'


def _links(links):
    """Return the links' table and what its numbers mean."""
    rows = []
    for link in links:
        shown = {**link, 'controls_on_their_way': link['controls_not_received']
                 - link['controls_missing']}
        rows.append([_cell(shown[key]) for key, _, _ in LINK_COLUMNS])
    parts = ['<h2>Links</h2>', _table([header for _, header, _ in LINK_COLUMNS], rows), '<dl>']
    parts += [f'<dt>{html.escape(header)}</dt><dd>{html.escape(meaning)}.</dd>'
              for _, header, meaning in LINK_COLUMNS]
    parts.append('</dl>')
    return parts


def _table(headers, rows):
    """Return an HTML table; headers are HTML, a cell is text or ``(css class, HTML)``."""
    head = ''.join(f'<th>{h}</th>' for h in headers)
    body = ''.join('<tr>' + ''.join(_td(c) for c in row) + '</tr>' for row in rows)
    return f'<table><tr>{head}</tr>{body}</table>'


def _td(cell):
    if isinstance(cell, tuple):
        css, content = cell
        return f'<td class="{css}">{content}</td>'
    return f'<td>{cell}</td>'


def _cell(value):
    """Show a value as HTML: floats to 6 significant digits, lists joined, None and NaN '-'."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, (list, tuple)):
        return ', '.join(_cell(v) for v in value) or 'none'
    return html.escape(str(value))
