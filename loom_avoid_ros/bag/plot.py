"""Paper-style figures of a run from its bag (matplotlib, object-oriented API, Agg canvas).

* ``trajectories.png`` -- top-down view: the desired path (the recorded virtual target, else the
  mission from the run's parameters), robot and obstacle paths with matching time marks, the
  stretches where avoidance was engaged, and the closest approach with the safety circle r.
* ``time_histories.png`` -- u_ca with the turn-rate limit, the range rho with the safety distance
  r, and the time-to-collision rho / -rho_dot with tau_safe (and the engagement thresholds of a
  hysteresis rule); engaged intervals shaded on all three.
* ``perception.png`` (when the bag has the perception topic) -- loom with -1/tau_safe, LOS angle
  and LOS rate, engaged intervals shaded.

Truth (rho, rho_dot) comes from the tracker poses, as in the metrics. Figures are rendered in
memory and written only when all of them are complete; a bag that was not closed cleanly gets
"PARTIAL" in every title.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.controller import ControllerConfig, Engagement
from ..core.errors import BagError
from ..core.geometry import los_geometry
from ..core.params import AvoidanceParams
from .data import PoseSeries, RunData, RunParameters, seconds

__all__ = ['FIGURES', 'FIGURE_TOPICS', 'PlotContext', 'build_figures', 'render_png',
           'write_figures', 'engaged_intervals', 'time_to_collision']

FIGURES = ('trajectories', 'time_histories', 'perception')
"""Figure names (``NAME.png``)."""

FIGURE_TOPICS: dict[str, tuple[str, ...]] = {
    'trajectories': ('robot', 'obstacle'),
    'time_histories': ('robot', 'obstacle', 'u_ca', 'engaged'),
    'perception': ('perception',),
}
"""Quantities (keys of :data:`~.data.TOPICS`) each figure needs."""

_ROBOT, _OBSTACLE, _PATH, _ENGAGED = '#1f5fbf', '#d0591e', '0.45', '#c8102e'
_OTHER_COLORS = ('#6a3d9a', '#2ca02c', '#8c564b', '#e377c2', '#17becf')  # obstacles 2, 3, ...


@dataclass
class PlotContext:
    """What the figures show, gathered once.

    Attributes:
        run: The bag's data.
        params: Run parameters, or None (then r, tau_safe, limits are the defaults).
        t0: Time origin [s] of the time axes (the first robot pose stamp).
        partial: Text for titles when the bag was not closed cleanly, else empty.
        mark_every: Spacing of the time marks [s].
    """

    run: RunData
    params: RunParameters | None
    t0: float
    partial: str
    mark_every: float

    @property
    def law(self) -> AvoidanceParams:
        """Law parameters (defaults without run parameters)."""
        return self.params.law if self.params is not None else AvoidanceParams()

    @property
    def controller(self) -> ControllerConfig:
        """Controller tuning (defaults without run parameters)."""
        return self.params.controller if self.params is not None else ControllerConfig()

    def title(self, what: str) -> str:
        """Figure title: what, scenario, bag and the PARTIAL note."""
        name = self.params.scenario if self.params is not None and self.params.scenario else ''
        head = f'{what}: {name}' if name else what
        note = '' if self.params is not None else ' (no run parameters: default r, tau_safe)'
        return f'{head}\n{self.run.bag.path}{note}' + (f'\n{self.partial}' if self.partial else '')


def engaged_intervals(t: np.ndarray, engaged: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """[start, end) intervals [s] where ``engaged`` holds; each step lasts ``dt``."""
    engaged = np.asarray(engaged, dtype=bool)
    if engaged.size == 0:
        return []
    edges = np.diff(np.concatenate([[0], engaged.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(t[s]), float(t[e]) + dt) for s, e in zip(starts, ends)]


def time_to_collision(rho: np.ndarray, rho_dot: np.ndarray) -> np.ndarray:
    """Time-to-collision rho / -rho_dot [s] while approaching (rho_dot < 0), nan otherwise."""
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(rho_dot < 0.0, rho / -rho_dot, np.nan)


def _velocity(series: PoseSeries) -> np.ndarray:
    if series.has_velocity:
        return np.stack([series.vx, series.vy], axis=-1)
    t = series.t
    if t.size < 2:
        return np.zeros((t.size, 2))
    return np.stack([np.gradient(series.x, t), np.gradient(series.y, t)], axis=-1)


def _truth(ctx: PlotContext) -> dict[str, np.ndarray]:
    """Robot and obstacle at the robot's stamps; rho, rho_dot, TTC."""
    robot, obstacle = ctx.run.poses('robot', 'the figures'), ctx.run.poses('obstacle',
                                                                           'the figures')
    idx = np.clip(np.searchsorted(obstacle.t_ns, robot.t_ns, side='right') - 1, 0, None)
    oxy = np.stack([obstacle.x[idx], obstacle.y[idx]], axis=-1)
    ov = _velocity(obstacle)[idx]
    rxy = np.stack([robot.x, robot.y], axis=-1)
    geo = los_geometry(rxy, _velocity(robot), oxy, ov)
    rho, rho_dot = np.atleast_1d(geo.rho), np.atleast_1d(geo.rho_dot)
    others = _other_obstacles(ctx, robot, rxy)
    if others:  # several obstacles: rho and TTC of the nearest one at each step
        all_rho = np.stack([rho, *(o['rho'] for o in others)], axis=-1)
        all_dot = np.stack([rho_dot, *(o['rho_dot'] for o in others)], axis=-1)
        near = np.argmin(all_rho, axis=-1)
        pick = np.arange(rho.size)
        rho, rho_dot = all_rho[pick, near], all_dot[pick, near]
    return {'t': robot.t - ctx.t0, 't_ns': robot.t_ns, 'robot_x': robot.x, 'robot_y': robot.y,
            'obstacle_x': oxy[:, 0], 'obstacle_y': oxy[:, 1], 'rho': rho, 'rho_dot': rho_dot,
            'ttc': time_to_collision(rho, rho_dot), 'others': others}


def _other_obstacles(ctx: PlotContext, robot: PoseSeries, rxy: np.ndarray
                     ) -> list[dict[str, Any]]:
    """The obstacles after the first (several-obstacle runs), at the robot's stamps."""
    if ctx.params is None or not ctx.params.multi:
        return []
    from .multi import obstacle_poses

    out = []
    series = obstacle_poses(ctx.run, ctx.params, 'the figures')
    for name in ctx.params.obstacle_ids[1:]:
        o = series[name]
        idx = np.clip(np.searchsorted(o.t_ns, robot.t_ns, side='right') - 1, 0, None)
        oxy = np.stack([o.x[idx], o.y[idx]], axis=-1)
        geo = los_geometry(rxy, _velocity(robot), oxy, _velocity(o)[idx])
        out.append({'name': name, 'x': oxy[:, 0], 'y': oxy[:, 1],
                    'rho': np.atleast_1d(geo.rho), 'rho_dot': np.atleast_1d(geo.rho_dot)})
    return out


def _engaged(ctx: PlotContext, truth: dict[str, np.ndarray]
             ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(t relative [s], engaged per step, step [s]) of the recorded engagement, if any."""
    if not ctx.run.has('engaged'):
        return None
    d = ctx.run.debug('engaged', 'the engaged intervals')
    t = seconds(d['t_ns']) - ctx.t0
    dt = ctx.params.dt if ctx.params is not None else (
        float(np.median(np.diff(t))) if t.size > 1 else 0.0)
    return t, d['value'], dt


def _shade(ax: Any, intervals: list[tuple[float, float]], label: bool) -> None:
    for k, (a, b) in enumerate(intervals):
        ax.axvspan(a, b, color=_ENGAGED, alpha=0.12, lw=0,
                   label='avoidance engaged' if label and k == 0 else None)


def _new_figure(height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, height), layout='constrained')
    FigureCanvasAgg(fig)
    return fig


def _trajectories(ctx: PlotContext) -> Any:
    truth = _truth(ctx)
    fig = _new_figure(7.0)
    ax = fig.add_subplot()
    ax.set_gid('trajectories')
    if ctx.run.has('target'):
        target = ctx.run.target()
        ax.plot(target['x'], target['y'], '--', color=_PATH, lw=1.5, gid='desired',
                label='desired path (virtual target)')
    elif ctx.params is not None and ctx.params.trajectory is not None:
        line = ctx.params.trajectory.polyline()
        ax.plot(line[:, 0], line[:, 1], '--', color=_PATH, lw=1.5, gid='desired',
                label='desired path (mission parameters)')
    ax.plot(truth['robot_x'], truth['robot_y'], '-', color=_ROBOT, lw=1.8, gid='robot',
            label='robot')
    first = ctx.params.obstacle_ids[0] if ctx.params is not None and ctx.params.multi else ''
    ax.plot(truth['obstacle_x'], truth['obstacle_y'], '-', color=_OBSTACLE, lw=1.8,
            gid='obstacle', label=f'obstacle {first}' if first else 'obstacle')
    for k, other in enumerate(truth['others']):
        color = _OTHER_COLORS[k % len(_OTHER_COLORS)]
        ax.plot(other['x'], other['y'], '-', color=color, lw=1.8,
                gid=f'obstacle_{other["name"]}', label=f'obstacle {other["name"]}')
        ax.plot(other['x'][0], other['y'][0], '^', color=color, ms=8)
    engaged = _engaged(ctx, truth)
    if engaged is not None:
        t_e, on, dt = engaged
        first = True
        for a, b in engaged_intervals(t_e, on, dt):
            sel = (truth['t'] >= a - 1e-9) & (truth['t'] < b - 1e-9)
            ax.plot(truth['robot_x'][sel], truth['robot_y'][sel], '-', color=_ENGAGED, lw=4,
                    alpha=0.45, solid_capstyle='round', gid='engaged',
                    label='robot, avoidance engaged' if first else None)
            first = False
    # matching time marks on both paths
    t = truth['t']
    marks = np.arange(0.0, t[-1] + 1e-9, ctx.mark_every) if t.size else np.array([])
    idx = np.clip(np.searchsorted(t, marks), 0, max(t.size - 1, 0)).astype(int)
    ax.plot(truth['robot_x'][idx], truth['robot_y'][idx], 'o', ms=4, color=_ROBOT,
            gid='robot_marks')
    ax.plot(truth['obstacle_x'][idx], truth['obstacle_y'][idx], 's', ms=4, color=_OBSTACLE,
            gid='obstacle_marks', label=f'time marks every {ctx.mark_every:g} s')
    for k, other in enumerate(truth['others']):
        ax.plot(other['x'][idx], other['y'][idx], 's', ms=4,
                color=_OTHER_COLORS[k % len(_OTHER_COLORS)], gid=f'obstacle_{other["name"]}_marks')
    span = max(float(np.ptp(truth['robot_x'])) if t.size else 1.0, 1e-6)
    for key, dy in (('robot', 7), ('obstacle', -11)):
        last = None
        for k, i in enumerate(idx):
            here = np.array([truth[f'{key}_x'][i], truth[f'{key}_y'][i]])
            if last is not None and np.hypot(*(here - last)) < 0.03 * span:
                continue  # standing still: one label is enough
            last = here
            ax.annotate(f'{marks[k]:g} s' if k == 0 else f'{marks[k]:g}', tuple(here),
                        textcoords='offset points', xytext=(4, dy), fontsize=7,
                        color=_ROBOT if key == 'robot' else _OBSTACLE)
    # closest approach
    if t.size:
        i = int(np.nanargmin(truth['rho']))
        rx, ry = truth['robot_x'][i], truth['robot_y'][i]
        ox, oy = truth['obstacle_x'][i], truth['obstacle_y'][i]
        for other in truth['others']:  # the nearest obstacle at the closest approach
            if np.hypot(other['x'][i] - rx, other['y'][i] - ry) < np.hypot(ox - rx, oy - ry):
                ox, oy = other['x'][i], other['y'][i]
        ax.plot([rx, ox], [ry, oy], ':', color='k', lw=1, gid='closest',
                label=rf'closest approach: $\rho$ = {truth["rho"][i]:.2f} m at t = {t[i]:.2f} s')
        from matplotlib.patches import Circle

        ax.add_patch(Circle((ox, oy), ctx.law.r, fill=False, ls='--', color=_OBSTACLE,
                            gid='safety_circle',
                            label=f'safety distance r = {ctx.law.r:g} m'))
        ax.plot(truth['robot_x'][0], truth['robot_y'][0], '^', color=_ROBOT, ms=8,
                label='start')
        ax.plot(truth['obstacle_x'][0], truth['obstacle_y'][0], '^', color=_OBSTACLE, ms=8)
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    ax.set_title(ctx.title('Trajectories (top view)'), fontsize=9)
    return fig


def _time_label(ctx: PlotContext) -> str:
    return 'time t [s]' if ctx.t0 == 0.0 else f'time since t0 = {ctx.t0:.3f} s [s]'


def _histories(ctx: PlotContext) -> Any:
    truth = _truth(ctx)
    u = ctx.run.debug('u_ca', 'the u_ca history')
    t_u = seconds(u['t_ns']) - ctx.t0
    engaged = _engaged(ctx, truth)
    intervals = engaged_intervals(*engaged) if engaged is not None else []
    fig = _new_figure(8.5)
    ax_u, ax_rho, ax_ttc = fig.subplots(3, 1, sharex=True)
    limit = ctx.controller.turn_rate_limit
    ax_u.plot(t_u, u['value'], color=_ROBOT, lw=1.2, gid='u_ca', label=r'$u_{ca}$ (recorded)')
    for s in (1, -1):
        ax_u.axhline(s * limit, color='k', ls='--', lw=0.8, gid='turn_rate_limit',
                     label=f'turn-rate limit ±{limit:g} rad/s' if s == 1 else None)
    ax_u.set_ylabel(r'$u_{ca}$ [rad/s]')
    ax_u.set_gid('u_ca')
    ax_rho.plot(truth['t'], truth['rho'], color=_ROBOT, lw=1.2, gid='rho',
                label=r'range $\rho$ (tracker poses)')
    ax_rho.axhline(ctx.law.r, color=_ENGAGED, ls='--', lw=1, gid='r',
                   label=f'safety distance r = {ctx.law.r:g} m')
    ax_rho.set_ylabel(r'range $\rho$ [m]')
    ax_rho.set_ylim(bottom=0.0)
    ax_rho.set_gid('rho')
    ttc = truth['ttc']
    ax_ttc.plot(truth['t'], ttc, color=_ROBOT, lw=1.2, gid='ttc',
                label=r'time-to-collision $\rho / (-\dot\rho)$ while approaching')
    ax_ttc.axhline(ctx.law.tau_safe, color=_ENGAGED, ls='--', lw=1, gid='tau_safe',
                   label=rf'$\tau_{{safe}}$ = {ctx.law.tau_safe:g} s')
    controller = ctx.controller
    top = 20.0
    if controller.engagement is Engagement.HYSTERESIS:
        ax_ttc.axhline(controller.engage_ttc, color='0.3', ls=':', lw=1, gid='engage_ttc',
                       label=f'engage at TTC <= {controller.engage_ttc:g} s')
        if math.isfinite(controller.release_ttc):
            ax_ttc.axhline(controller.release_ttc, color='0.6', ls=':', lw=1, gid='release_ttc',
                           label=f'release at TTC > {controller.release_ttc:g} s')
        top = max(top, 1.25 * (controller.release_ttc if math.isfinite(controller.release_ttc)
                               else controller.engage_ttc))
    ax_ttc.set_ylim(0.0, top)
    ax_ttc.set_ylabel('time-to-collision [s]')
    ax_ttc.set_xlabel(_time_label(ctx))
    ax_ttc.set_gid('ttc')
    for k, ax in enumerate((ax_u, ax_rho, ax_ttc)):
        _shade(ax, intervals, label=k == 0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize=7)
    if np.any(ttc > top):
        ax_ttc.text(0.01, 0.95, f'values above {top:g} s not shown', transform=ax_ttc.transAxes,
                    fontsize=7, va='top')
    ax_u.set_title(ctx.title('Avoidance command, range and time-to-collision'), fontsize=9)
    return fig


def _perception(ctx: PlotContext) -> Any:
    if ctx.params is not None and ctx.params.multi and not ctx.run.has('perception'):
        from .multi import multi_perception
        streams = multi_perception(ctx.run)
    else:
        streams = {'': ctx.run.perception()}
    p = next(iter(streams.values()))
    t = seconds(p['t_ns']) - ctx.t0
    engaged = _engaged(ctx, {}) if ctx.run.has('engaged') else None
    intervals = engaged_intervals(*engaged) if engaged is not None else []
    fig = _new_figure(8.0)
    ax_l, ax_a, ax_r = fig.subplots(3, 1, sharex=True)
    ax_l.plot(t, p['loom'], color=_ROBOT, lw=1.2, gid='loom',
              label=r'loom $l = \min(\dot\rho/\rho, 0)$')
    ax_l.axhline(-1.0 / ctx.law.tau_safe, color=_ENGAGED, ls='--', lw=1, gid='loom_safe',
                 label=rf'$-1/\tau_{{safe}}$ = {-1.0 / ctx.law.tau_safe:g} 1/s')
    if ctx.controller.engagement is Engagement.HYSTERESIS:
        ax_l.axhline(-1.0 / ctx.controller.engage_ttc, color='0.3', ls=':', lw=1,
                     label=f'engage threshold -1/({ctx.controller.engage_ttc:g} s)')
    ax_l.set_ylabel('loom [1/s]')
    ax_a.plot(t, p['los'], color=_ROBOT, lw=1.2, gid='los',
              label=r'LOS angle $\lambda$ (wrapped to $(-\pi, \pi]$)')
    ax_a.set_ylabel(r'LOS angle $\lambda$ [rad]')
    ax_r.plot(t, p['los_rate'], color=_ROBOT, lw=1.2, gid='los_rate',
              label=r'LOS rate $\dot\lambda$')
    if len(streams) > 1 or '' not in streams:  # several obstacles: one line per id
        for ax in (ax_l, ax_a, ax_r):
            ax.lines[0].set_label(f'{ax.lines[0].get_label()}: {next(iter(streams))}')
        for k, (name, q) in enumerate(list(streams.items())[1:]):
            color = _OTHER_COLORS[k % len(_OTHER_COLORS)]
            tq = seconds(q['t_ns']) - ctx.t0
            for ax, key in ((ax_l, 'loom'), (ax_a, 'los'), (ax_r, 'los_rate')):
                ax.plot(tq, q[key], color=color, lw=1.2, gid=f'{key}_{name}', label=name)
    ax_r.set_ylabel(r'LOS rate $\dot\lambda$ [rad/s]')
    ax_r.set_xlabel(_time_label(ctx))
    for k, ax in enumerate((ax_l, ax_a, ax_r)):
        _shade(ax, intervals, label=k == 0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize=7)
    ax_l.set_title(ctx.title('Perception (what the camera measures)'), fontsize=9)
    return fig


_BUILDERS = {'trajectories': _trajectories, 'time_histories': _histories,
             'perception': _perception}


def _auto_marks(duration: float) -> float:
    for step in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0):
        if duration / step <= 12:
            return step
    return 10 ** math.ceil(math.log10(max(duration / 12, 1.0)))


def build_figures(run: RunData, params: RunParameters | None,
                  figures: Sequence[str] | None = None, mark_every: float | None = None
                  ) -> tuple[dict[str, Any], dict[str, str]]:
    """Build the figures (matplotlib Figures, not yet written).

    Args:
        run: The bag's data.
        params: The run's parameters (r, tau_safe, limits), or None for the defaults.
        figures: Names from :data:`FIGURES`; default: all whose topics the bag has (the
            trajectories and time histories are always required).
        mark_every: Spacing of the time marks [s]; default: about ten marks.

    Returns:
        ({name: Figure}, {name: why it was skipped}).

    Raises:
        BagError: A requested figure's topic is missing (names the topic).
    """
    wanted = list(figures) if figures else list(FIGURES)
    unknown = [f for f in wanted if f not in FIGURES]
    if unknown:
        raise BagError(f'unknown figure {unknown[0]!r} (known: {", ".join(FIGURES)})')
    skipped: dict[str, str] = {}
    if params is not None and params.multi:  # several obstacles: the first on 'obstacle'
        from .multi import resolve_topic
        run.topics['obstacle'] = resolve_topic(run, params.obstacle_topics[0])
    for name in list(wanted):
        missing = run.missing(FIGURE_TOPICS[name])
        if name == 'perception' and missing and params is not None and params.multi:
            from .multi import has_multi_perception
            missing = [] if has_multi_perception(run) else missing
        if missing and not figures and name == 'perception':
            skipped[name] = f'topic {missing[0]} is missing'
            wanted.remove(name)
        elif missing:
            have = ', '.join(run.bag.topics) or 'none'
            raise BagError(f'{run.bag.path}: topic {missing[0]} is missing (needed for '
                           f'{name}.png); topics in the bag: {have}')
    robot = run.poses('robot', 'the figures')
    if robot.t.size == 0:
        raise BagError(f'{run.bag.path}: {robot.topic} has no messages')
    t0 = float(robot.t[0]) if abs(float(robot.t[0])) > 1e-9 else 0.0
    duration = float(robot.t[-1] - robot.t[0])
    partial = ''
    if not run.bag.closed_cleanly:
        partial = (f'PARTIAL: bag not closed cleanly, data up to t = '
                   f'{run.bag.end_ns * 1e-9 - t0:.2f} s')
    ctx = PlotContext(run, params, t0, partial,
                      mark_every if mark_every else _auto_marks(duration))
    return {name: _BUILDERS[name](ctx) for name in wanted}, skipped


def render_png(figure: Any, dpi: int = 120) -> bytes:
    """A figure as PNG bytes."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format='png', dpi=dpi)
    return buffer.getvalue()


def write_figures(figures: dict[str, Any], out_dir: str | Path, dpi: int = 120) -> list[Path]:
    """Render every figure, then write them all (nothing is written if one fails).

    Raises:
        BagError: The output folder cannot be created or written.
    """
    rendered = {name: render_png(fig, dpi) for name, fig in figures.items()}
    out = Path(out_dir)
    written = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, data in rendered.items():
            path = out / f'{name}.png'
            tmp = path.with_name(f'.{name}.png.tmp')
            tmp.write_bytes(data)
            tmp.replace(path)
            written.append(path)
    except OSError as exc:
        raise BagError(f'{out}: cannot write the figures: {exc.strerror or exc}') from None
    return written
