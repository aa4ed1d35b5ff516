"""
PNG plots like the paper's figures, from a run's time series (matplotlib, Agg backend).

Absolute plot: positions (m), speeds (m/s) and controls (m/s^2) of every vehicle. Relative plot:
gaps z_k (m), relative speeds z_k^v (m/s) and local controls u_k^l (m/s^2) of every follower; with
delay compensation the regulated gap is drawn dashed beside the physical one.
"""
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
from matplotlib.ticker import MaxNLocator  # noqa: E402


def _panels(title, rows):
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.4 * len(rows)), sharex=True)
    fig.suptitle(title)
    for ax, (label, _) in zip(axes, rows):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel('t (s)')
    return fig, axes


def plot_absolute(t, y, v, u, path, title):
    """
    Plot positions, speeds and controls of every vehicle over time ``t`` (s).

    Positions, speeds and controls of every vehicle (columns, leader first) over time ``t`` (s).
    """
    rows = [('y (m)', y), ('v (m/s)', v), ('u (m/s$^2$)', u)]
    fig, axes = _panels(title, rows)
    for ax, (_, data) in zip(axes, rows):
        for k in range(data.shape[1]):
            ax.plot(t, data[:, k], lw=1, label=f'vehicle {k}')
    axes[0].legend(fontsize=7, ncol=3)
    return _save(fig, path)


def plot_relative(t, gaps, rel_speeds, u_local, path, title, regulated_gaps=None):
    """Gaps, relative speeds and local controls of every follower (columns 1..n) over ``t`` (s)."""
    rows = [('$z_k$ (m)', gaps), ('$z_k^v$ (m/s)', rel_speeds), ('$u_k^l$ (m/s$^2$)', u_local)]
    fig, axes = _panels(title, rows)
    for ax, (_, data) in zip(axes, rows):
        for k in range(data.shape[1]):
            ax.plot(t, data[:, k], lw=1, label=f'follower {k + 1}')
    if regulated_gaps is not None:
        for k in range(regulated_gaps.shape[1]):
            axes[0].plot(t, regulated_gaps[:, k], lw=0.8, ls='--', color=f'C{k}')
        axes[0].set_title(
            'solid: physical gap, dashed: regulated gap $y_{k-1}(t-\\theta) - y_k(t)$', fontsize=8)
    axes[0].legend(fontsize=7, ncol=3)
    return _save(fig, path)


def plot_run(result, scenario, out_dir):
    """Both plots of a :class:`~platoon_ros.core.simulator.SimResult`; returns the PNG paths."""
    out_dir = Path(out_dir)
    delayed = scenario.theta_s > 0.0 and scenario.terms.delay_compensation
    return [
        plot_absolute(result.t, result.y, result.v, result.u,
                      out_dir / f'{scenario.name}_absolute.png',
                      f'{scenario.name}: absolute values'),
        plot_relative(result.t, result.gaps_m, result.rel_speeds_mps, result.u_local,
                      out_dir / f'{scenario.name}_relative.png',
                      f'{scenario.name}: relative values',
                      regulated_gaps=result.z_reg if delayed else None),
    ]


def plot_tuning(report, path):
    """Cost against beta (1/s) of a tuning report (grid and refinement points)."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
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


def plot_comparison_errors(times, errors, labels, path, title):
    """
    Spacing errors (m) of every follower, one panel per combination of ``platoon compare``.

    :param times: per combination, the sample times (s).
    :param errors: per combination, samples x followers spacing errors (m).
    :param labels: per combination, a panel title.
    """
    fig, axes = plt.subplots(len(errors), 1, figsize=(8, 1.9 * len(errors) + 0.6), sharex=True,
                             squeeze=False)
    fig.suptitle(title, fontsize=9)
    for ax, t, e, label in zip(axes[:, 0], times, errors, labels):
        for k in range(e.shape[1]):
            ax.plot(t, e[:, k], lw=0.8, color=plt.cm.viridis(k / max(1, e.shape[1] - 1)))
        ax.set_title(label, fontsize=8)
        ax.set_ylabel('e (m)')
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel('t (s); colour: follower 1 (dark) to n (light)')
    return _save(fig, path)


def plot_string_gains(rows, labels, path, title):
    """
    Plot the peak string-stability gains of followers 2..n for every combination.

    Peak string-stability gains of followers 2..n for every combination (1 = the stability bound).
    """
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for row, label in zip(rows, labels):
        gains = [float('nan') if g is None else g for g in row['string_gain_peak']]
        ax.plot(range(2, len(gains) + 2), gains, 'o-', ms=3, lw=1, label=label)
    ax.axhline(1.0, color='k', lw=0.8, ls='--')
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel('follower k')
    ax.set_ylabel('$\\|e_k\\|_\\infty / \\|e_{k-1}\\|_\\infty$')
    ax.set_title(title, fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    return _save(fig, path)


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
