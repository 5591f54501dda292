"""The campaign's figures (PNG; matplotlib figures without pyplot, so no global state)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from . import CONTROLLER_TITLES, CONTROLLERS
from .results import CampaignResult
from .sampling import ANGLE_RANGES

__all__ = ['COLOURS', 'plot_campaign']

COLOURS = {'none': '#7f7f7f', 'paper': '#d62728', 'node': '#1f77b4', 'hysteresis': '#9467bd',
           'reference': '#2ca02c'}
"""Line colour of each controller."""

_SPEED_BINS = 10
_ANGLE_BINS = 9


def _panels(rows: int, cols: int, width: float, height: float) -> tuple[Figure, Any]:
    """A figure of rows x cols panels (each width x height [in]) sharing the y axis."""
    fig = Figure(figsize=(width * cols, height * rows))
    return fig, fig.subplots(rows, cols, squeeze=False, sharey=True)


def _family_panels(n: int) -> tuple[Figure, Any]:
    """A figure with one panel per family, three to a row, sharing the y axis."""
    cols = min(3, n)
    return _panels(math.ceil(n / cols), cols, 4.2, 3.3)


def _finish_panels(fig: Figure, axes: Any, n: int, ylabel: str) -> None:
    """Hide the unused panels, label the rows, put the legend in the first panel."""
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    axes.flat[0].legend(fontsize=7, loc='upper left')
    fig.tight_layout()


def _binned_rate(x: np.ndarray, hit: np.ndarray, edges: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres and the rate of ``hit`` per bin of ``x`` (nan for empty bins)."""
    idx = np.clip(np.digitize(x, edges) - 1, 0, len(edges) - 2)
    counts = np.bincount(idx, minlength=len(edges) - 1)
    hits = np.bincount(idx, weights=hit.astype(float), minlength=len(edges) - 1)
    with np.errstate(invalid='ignore', divide='ignore'):
        rate = np.where(counts > 0, hits / np.maximum(counts, 1), np.nan)
    return 0.5 * (edges[:-1] + edges[1:]), rate


def plot_campaign(result: CampaignResult, folder: Path, prefix: str = '') -> dict[str, Path]:
    """Write the campaign's figures (PNG); returns name -> path.

    ``headline``: collision rate against obstacle speed, all families pooled;
    ``collision_vs_speed`` and ``anti_target_vs_speed``: per family;
    ``collision_vs_angle``: per family with a swept angle; ``rho_min``: distributions.
    """
    folder.mkdir(parents=True, exist_ok=True)
    runs = result.runs
    params = result.law.params
    names = [c for c in CONTROLLERS if c in runs[0].results]
    speed_min = result.settings.speed_min
    edges_v = np.linspace(speed_min, max(params.v_o_max, speed_min + 1e-6), _SPEED_BINS + 1)
    out: dict[str, Path] = {}

    def save(fig: Figure, name: str) -> None:
        path = folder / f'{prefix}{name}.png'
        fig.savefig(path, dpi=110)
        out[name] = path

    def speed_axes(ax: Any) -> None:
        ax.axvline(params.v_r_max, color='k', lw=0.8, ls=':')
        ax.set_xlabel('obstacle speed [m/s]')
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)

    # Headline: all families pooled.
    fig, grid = _panels(1, 2, 5.25, 4.0)
    axes = grid[0]
    speeds = np.concatenate([r.column('speed') for r in runs])
    for ax, key, title in ((axes[0], 'collided', 'collision (rho <= r)'),
                           (axes[1], 'entered_anti_target', 'entered T')):
        for name in names:
            hit = getattr(result.pooled(name), key)
            centres, rate = _binned_rate(speeds, hit, edges_v)
            ax.plot(centres, rate, 'o-', color=COLOURS[name], label=CONTROLLER_TITLES[name])
        speed_axes(ax)
        ax.set_title(f'{title}, all families ({len(speeds)} encounters)', fontsize=10)
    axes[0].set_ylabel('rate')
    axes[1].legend(fontsize=8, loc='upper right')
    for ax in axes:
        ax.text(params.v_r_max, 0.97, ' V_r,max', fontsize=8, va='top')
    fig.tight_layout()
    save(fig, 'headline')

    for key, name_png, label in (('collided', 'collision_vs_speed', 'collision rate'),
                                 ('entered_anti_target', 'anti_target_vs_speed',
                                  'rate of entering T')):
        fig, axes = _family_panels(len(runs))
        for ax, run in zip(axes.flat, runs):
            for name in names:
                centres, rate = _binned_rate(run.column('speed'),
                                             getattr(run.results[name], key), edges_v)
                ax.plot(centres, rate, 'o-', ms=3, color=COLOURS[name],
                        label=CONTROLLER_TITLES[name])
            speed_axes(ax)
            ax.set_title(f'{run.family} (n = {run.n})', fontsize=10)
        _finish_panels(fig, axes, len(runs), label)
        save(fig, name_png)

    angled = [r for r in runs if ANGLE_RANGES[r.family][0] != ANGLE_RANGES[r.family][1]]
    if angled:
        edges_a = np.linspace(0.0, 180.0, _ANGLE_BINS + 1)
        fig, axes = _panels(1, len(angled), 4.2, 3.3)
        for ax, run in zip(axes.flat, angled):
            angle = np.abs(np.degrees(run.column('angle')))
            for name in names:
                centres, rate = _binned_rate(angle, run.results[name].collided, edges_a)
                ax.plot(centres, rate, 'o-', ms=3, color=COLOURS[name],
                        label=CONTROLLER_TITLES[name])
            ax.set_xlabel('approach angle |theta| [deg] (180: head-on, 0: from behind)')
            ax.set_title(f'{run.family} (n = {run.n})', fontsize=10)
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.3)
        axes[0, 0].set_ylabel('collision rate')
        axes[0, 0].legend(fontsize=7, loc='upper left')
        fig.tight_layout()
        save(fig, 'collision_vs_angle')

    fig, axes = _family_panels(len(runs))
    for ax, run in zip(axes.flat, runs):
        for name in names:
            rho = np.sort(np.maximum(run.results[name].rho_min, 1e-4))
            ax.step(rho, np.arange(1, len(rho) + 1) / len(rho), where='post',
                    color=COLOURS[name], label=CONTROLLER_TITLES[name])
        ax.axvline(params.r, color='k', lw=0.8, ls=':')
        ax.set_xscale('log')
        ax.set_xlim(1e-3, 20.0)
        ax.set_xlabel('rho_min [m] (dotted: r)')
        ax.set_title(f'{run.family}', fontsize=10)
        ax.grid(alpha=0.3)
    _finish_panels(fig, axes, len(runs), 'fraction of encounters <= x')
    save(fig, 'rho_min')
    return out
