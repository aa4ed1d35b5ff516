"""
PNG plots like the paper's figures, from a run's time series (matplotlib, Agg backend).

Absolute plot: positions (m), speeds (m/s) and controls (m/s^2) of every vehicle. Relative plot:
gaps z_k (m), relative speeds z_k^v (m/s) and local controls u_k^l (m/s^2) of every follower; with
delay compensation the regulated gap is drawn dashed beside the physical one. Residual plot (a run
with the own-sensor check on): each follower's |residual| and threshold (m/s^2) of
platoon_ros.core.detector, its detections and the attacks on its link.
"""
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
from matplotlib.lines import Line2D  # noqa: E402, I100  (the backend must be chosen first)
from matplotlib.patches import Patch  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from platoon_ros.core.metrics import ERROR_FLOOR_M, STRING_STABLE_GAIN  # noqa: E402

#: Resolution of every PNG (dots per inch): an 8 in wide figure is 800 px.
DPI = 100
#: At most about this many samples are drawn per line of a comparison panel (a panel is about
#: 350 px wide: more only makes the PNG larger).
PANEL_SAMPLES = 1500
#: Colours of a PNG's palette.
PNG_COLOURS = 128


def _panels(title, rows):
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.4 * len(rows)), sharex=True,
                             layout='constrained')
    fig.suptitle(title)
    for ax, (label, _) in zip(axes, rows):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel('t (s)')
    return fig, axes


def plot_absolute(t, y, v, u, path, title):
    """
    Plot positions, speeds and controls of every vehicle over time ``t`` (s).

    Plot positions, speeds and controls of every vehicle (columns, leader first) over t (s).
    """
    rows = [('y (m)', y), ('v (m/s)', v), ('u (m/s$^2$)', u)]
    fig, axes = _panels(title, rows)
    for ax, (_, data) in zip(axes, rows):
        for k in range(data.shape[1]):
            ax.plot(t, data[:, k], lw=1, color=_colour(k), label=f'vehicle {k}')
    axes[0].legend(fontsize=7, ncol=3)
    return _save(fig, path)


def plot_relative(t, gaps, rel_speeds, u_local, path, title, regulated_gaps=None):
    """Plot gaps, relative speeds and local controls of followers (columns 1..n) over ``t`` (s)."""
    rows = [('$z_k$ (m)', gaps), ('$z_k^v$ (m/s)', rel_speeds), ('$u_k^l$ (m/s$^2$)', u_local)]
    fig, axes = _panels(title, rows)
    for ax, (_, data) in zip(axes, rows):
        for k in range(data.shape[1]):
            ax.plot(t, data[:, k], lw=1, color=_colour(k + 1), label=f'follower {k + 1}')
    if regulated_gaps is not None:
        for k in range(regulated_gaps.shape[1]):
            axes[0].plot(t, regulated_gaps[:, k], lw=0.8, ls='--', color=_colour(k + 1))
        handles, labels = axes[0].get_legend_handles_labels()
        handles += [Line2D([], [], color='k', lw=1), Line2D([], [], color='k', lw=0.8, ls='--')]
        labels += ['physical gap', 'regulated gap $y_{k-1}(t-\\theta) - y_k(t)$']
        axes[0].legend(handles, labels, fontsize=7, ncol=4)
    else:
        axes[0].legend(fontsize=7, ncol=3)
    return _save(fig, path)


def plot_run(result, scenario, out_dir):
    """
    Write the plots of a :class:`~platoon_ros.core.simulator.SimResult`; return the PNG paths.

    Absolute and relative values, and the residual plot when the result has the own-sensor
    check's trace (``extra['residuals']``).
    """
    out_dir = Path(out_dir)
    delayed = scenario.theta_s > 0.0 and scenario.terms.delay_compensation
    paths = [
        plot_absolute(result.t, result.y, result.v, result.u,
                      out_dir / f'{scenario.name}_absolute.png',
                      f'{scenario.name}: absolute values'),
        plot_relative(result.t, result.gaps_m, result.rel_speeds_mps, result.u_local,
                      out_dir / f'{scenario.name}_relative.png',
                      f'{scenario.name}: relative values',
                      regulated_gaps=result.z_reg if delayed else None),
    ]
    if result.extra.get('residuals') is not None:
        paths.append(plot_residuals(result.extra['residuals'], result.extra.get('detections'),
                                    scenario.control_period_s,
                                    out_dir / f'{scenario.name}_residuals.png',
                                    f'{scenario.name}: the own-sensor check of u_(k-1)',
                                    scenario.attacks))
    return paths


def plot_residuals(residuals, detections, period_s, path, title, attacks=()):
    """
    Plot each follower's |residual| and threshold (m/s^2) over time (s), a panel per follower.

    Log scale: a clean noise-free run's residual is rounding (1e-14 m/s^2), an attack's can be
    1e6. Each detection is a marker on the residual and a dotted line; each attack on the
    follower's link is shaded from its start over its duration (run time).

    :param residuals: a :class:`~platoon_ros.core.detector.Residuals`, row n the period n.
    :param detections: per follower, ``[(period, residual, threshold)]``; None: none known.
    :param period_s: the control period (s).
    :param attacks: the run's :class:`~platoon_ros.core.attack.Attack` s.
    """
    residual, threshold = np.abs(residuals.residual_mps2), residuals.threshold_mps2
    residual = np.where(residual > 0.0, residual, np.nan)  # log scale: an exact 0 is a gap
    t = np.arange(residual.shape[0]) * period_s
    followers = residual.shape[1]
    fig, axes = plt.subplots(followers, 1, figsize=(8, 1.4 * followers + 1.2), sharex=True,
                             squeeze=False, layout='constrained')
    fig.suptitle(title, fontsize=9)
    marked = 'k'
    for i, ax in enumerate(axes[:, 0]):
        for attack in attacks:
            if attack.link == i + 1:
                ax.axvspan(attack.start_s, min(attack.start_s + attack.duration_s, t[-1]),
                           color='0.88')
        ax.plot(t, residual[:, i], lw=0.7, color=_colour(i + 1))
        ax.plot(t, threshold[:, i], lw=0.8, ls='--', color='k')
        for n, _, _ in (detections or [[]] * followers)[i]:
            if n < len(t):
                ax.axvline(t[n], color=marked, lw=0.8, ls=':')
                ax.plot(t[n], residual[n, i], 'v', ms=6, color=marked)
        ax.set_yscale('log')
        ax.set_ylabel(f'follower {i + 1}', fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.supylabel('|residual|, threshold (m/s$^2$)', fontsize=8)
    handles = [Line2D([], [], color='0.5', lw=0.7), Line2D([], [], color='k', lw=0.8, ls='--'),
               Line2D([], [], color=marked, ls=':', marker='v', ms=6),
               Patch(color='0.88')]
    fig.legend(handles, ['|residual| (colour of the follower)', 'threshold', 'detection',
                         'attack on its link'], loc='outside lower center', ncol=4, fontsize=7)
    axes[-1, 0].set_xlabel('t (s)', fontsize=8)
    return _save(fig, path)


def plot_tuning(report, path):
    """Cost against beta (1/s) of a tuning report (grid and refinement points)."""
    fig, ax = plt.subplots(figsize=(6, 3.5), layout='constrained')
    grid = report['grid']
    ax.plot([e['beta'] for e in grid], [e['cost'] for e in grid], 'o-', label='grid')
    if report['refined']:
        ax.plot([e['beta'] for e in report['refined']], [e['cost'] for e in report['refined']],
                'x', label='golden section')
    ax.axvline(report['best_beta'], color='k', lw=0.8, ls='--',
               label=f"best beta = {report['best_beta']:.2f}")
    ax.set_xlabel('beta (1/s)')
    ax.set_ylabel(f"cost {report['cost']}")
    ax.set_title(f"{report['scenario']}: {report['cost']} over {report['horizon_s']:g} s, "
                 f"leader {report['leader']}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_comparison_errors(times, errors, labels, path, title, columns=1):
    """
    Plot the spacing errors (m) of every follower, a panel per combination of platoon compare.

    A panel whose errors all stay below :data:`~platoon_ros.core.metrics.ERROR_FLOOR_M` shows
    that band and says so instead of drawing rounding noise as lines.

    :param times: per combination, the sample times (s).
    :param errors: per combination, samples x followers spacing errors (m).
    :param labels: per combination, a panel title.
    :param columns: panels per row (``platoon compare``: one per delay), filled row by row.
    """
    rows = -(-len(errors) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.6 * columns + 1.0, 1.7 * rows + 1.0),
                             sharex=True, squeeze=False, layout='constrained')
    fig.suptitle(title, fontsize=9)
    for ax, t, e, label in zip(axes.flat, times, errors, labels):
        ax.set_title(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
        if np.nanmax(np.abs(e), initial=0.0) < ERROR_FLOOR_M:
            ax.axhspan(-ERROR_FLOOR_M, ERROR_FLOOR_M, color='0.85')
            ax.set_ylim(-2 * ERROR_FLOOR_M, 2 * ERROR_FLOOR_M)
            ax.set_yticks([-ERROR_FLOOR_M, 0.0, ERROR_FLOOR_M],
                          labels=[f'{-ERROR_FLOOR_M:g}', '0', f'{ERROR_FLOOR_M:g}'])
            ax.text(0.5, 0.5, f'every |e| < {ERROR_FLOOR_M:g} m: rounding', ha='center',
                    va='center', transform=ax.transAxes, fontsize=8)
            continue
        step = max(1, len(t) // PANEL_SAMPLES)
        for k in range(e.shape[1]):
            ax.plot(t[::step], e[::step, k], lw=0.8, color=_colour(k + 1))
    for ax in axes.flat[len(errors):]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel('e (m)', fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('t (s)', fontsize=8)
    handles = [Line2D([], [], color=_colour(k + 1), lw=1) for k in range(errors[0].shape[1])]
    fig.legend(handles, [f'follower {k + 1}' for k in range(len(handles))],
               loc='outside lower center', ncol=len(handles), fontsize=7)
    return _save(fig, path)


def plot_string_gains(rows, labels, path, title):
    """
    Plot the peak string-stability gains of followers 2..n for every combination.

    Plot the peak string-stability gains of followers 2..n of each combination with any.

    Colour by law, line style by delay; the dashed black line is the bound
    (:data:`~platoon_ros.core.metrics.STRING_STABLE_GAIN`). Combinations without a gain (their
    errors are rounding) are named below the plot instead of drawn.
    """
    fig, ax = plt.subplots(figsize=(8, 4), layout='constrained')
    laws = list(dict.fromkeys(row['law'] for row in rows))
    delays = list(dict.fromkeys(row['theta_s'] for row in rows))
    styles = ('-', '--', ':', '-.')
    markers = ('o', 's', '^', 'D')
    empty = []
    for row, label in zip(rows, labels):
        gains = np.array([np.nan if g is None else g for g in row['string_gain_peak']],
                         dtype=float)
        if not np.isfinite(gains).any():
            empty.append(label)
            continue
        d = delays.index(row['theta_s'])
        ax.plot(range(2, len(gains) + 2), gains, ls=styles[d % len(styles)],
                marker=markers[d % len(markers)], ms=3, lw=1,
                color=_colour(laws.index(row['law'])), label=label)
    ax.axhline(STRING_STABLE_GAIN, color='k', lw=0.8, ls='--',
               label=f'string stable at or below {STRING_STABLE_GAIN:g}')
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel('follower k')
    ax.set_ylabel('$\\|e_k\\|_\\infty / \\|e_{k-1}\\|_\\infty$')
    fig.suptitle(title, fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.legend(loc='outside right upper', fontsize=7)
    if empty:
        fig.supxlabel(f'no gain (errors below {ERROR_FLOOR_M:g} m, rounding): ' + '; '.join(empty),
                      fontsize=7)
    return _save(fig, path)


def _colour(i):
    """Return the i-th colour of the plots: matplotlib's tab10, then tab20's lighter half."""
    return plt.cm.tab10(i) if i < 10 else plt.cm.tab20((2 * i + 1) % 20)


def _save(fig, path):
    """
    Write ``fig`` as a PNG of at most PNG_COLOURS colours and close it.

    A palette takes a third of the bytes of full colour, which antialiased lines over thousands
    of samples make large.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.set_dpi(DPI)
    fig.canvas.draw()
    image = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())).convert('RGB')
    image.quantize(colors=PNG_COLOURS).save(path, optimize=True)
    plt.close(fig)
    return path


def plot_attack_gaps(study, link, path, title):
    """
    Plot the attacked follower's physical gap (m), a panel per attack of ``platoon attack``.

    Undefended and defended runs in one panel; the attack's window shaded, each detection a tick.

    :param study: ``[(Outcome, SimResult), ...]`` of platoon_ros.core.attack_study.run_study.
    :param link: the attacked follower k.
    """
    pairs = [study[i:i + 2] for i in range(0, len(study), 2)]
    fig, axes = plt.subplots(len(pairs), 1, figsize=(8, 1.8 * len(pairs) + 0.8), sharex=True,
                             squeeze=False, layout='constrained')
    fig.suptitle(title, fontsize=8)
    for ax, pair in zip(axes[:, 0], pairs):
        for (row, result), colour in zip(pair, (_colour(3), _colour(2))):
            label = 'detector on' if row.defended else 'detector off'
            ax.plot(result.t, result.gaps_m[:, link - 1], lw=0.8, color=colour, label=label)
            for n, _, _ in (result.extra.get('detections') or [[]] * link)[link - 1]:
                ax.axvline(n * (result.t[1] - result.t[0]), color=colour, lw=0.6, ls=':')
        ax.set_title(pair[0][0].attack, fontsize=8)
        ax.set_ylabel('gap (m)', fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel('t (s)', fontsize=8)
    axes[0, 0].legend(fontsize=7, loc='lower left')
    return _save(fig, path)
