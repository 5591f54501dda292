"""Offline re-run of perception and avoidance on a bag's recorded poses (no ROS).

The same code as the nodes: frames are paired from ``robot/pose`` and ``obstacle/pose`` by the
perception emulator's rules (``exact`` or ``latest`` pairing, velocities from the Odometry twist
or a :class:`~loom_avoid_ros.core.perception.VelocityEstimator`), measured by
:class:`~loom_avoid_ros.core.perception.PerceptionModel` with the run's seed, and fed with the
recorded ``odom`` to the node's own :class:`~loom_avoid_ros.core.session.AvoidanceSession`
(acceleration differentiated with the run's ``accel_time_constant`` and ``accel_min_dt``,
mission time from the first odometry stamp, the start-up speed slew and the non-finite guard).

When the steps happen: with ``lockstep`` (simulation) one step per frame that has odometry of
the same stamp, as the node does; otherwise at the recorded commands' stamps (or, without
them, at the odometry stamps), each with the newest odometry and the newest measurement at or
before it -- an approximation of a timer-driven node on a robot, whose arrival delays the bag
does not know.

The re-run is open loop: the robot moves as recorded, whatever the re-computed commands say.
``rho_min``, ``tau_min``, ``collided``, ``entered_anti_target`` and ``max_tracking_error``
therefore describe the recorded motion; u_ca, engagement and saturation come from the re-run.
Metrics are :func:`~loom_avoid_ros.core.metrics.summarize` with the sim's definitions (truth from
the tracker poses, saturated = engaged and |omega| on the turn-rate limit), so on a simulated
bag they reproduce the demo's ``summary.json``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.controller import Mode
from ..core.errors import BagError
from ..core.geometry import los_geometry
from ..core.metrics import SUMMARY_KEYS, saturated_commands, summarize
from ..core.pairing import PosePairer, PoseSample, Rejection
from ..core.session import AvoidanceSession, OdometrySample
from .camera_frames import camera_frames, camera_parameters
from .data import PoseSeries, RunData, RunParameters, seconds
from .perceive import perceive_frames

__all__ = ['Evaluation', 'evaluate_run', 'compare_summaries']


@dataclass
class Evaluation:
    """Result of an offline re-run.

    Attributes:
        steps: Control steps re-computed.
        duration: Span of the steps [s] (summary's sim_duration).
        summary: Metrics of the re-run (the keys of the demo's summary.json).
        recorded_summary: The same metrics from the recorded controller outputs (u_ca, engaged,
            cmd_vel), None without them.
        agreement: Re-computed vs recorded commands, None without recorded commands.
        columns: Per-step arrays: t [s], v [m/s], omega [rad/s], u_ca, u_tr [rad/s], engaged,
            saturated, mode, rho [m], rho_dot [m/s], robot_x, robot_y, target_x, target_y [m].
        frames: Perception frames processed; measurements: valid measurements released.
        rejected: Inputs the nodes would have rejected, by reason.
        loop_time: Wall time of the re-run [s].
        perception: What was re-run: ``tracker poses`` (the emulator), ``camera images`` (the
            camera pipeline, :mod:`.camera_frames`) or ``recorded perception`` (a camera bag
            without images: the avoidance node only).
    """

    steps: int
    duration: float
    summary: dict[str, Any]
    recorded_summary: dict[str, Any] | None
    agreement: dict[str, Any] | None
    columns: dict[str, np.ndarray]
    frames: int = 0
    measurements: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    loop_time: float = 0.0
    perception: str = 'tracker poses'


def _frames(robot: PoseSeries, obstacle: PoseSeries, params: RunParameters,
            rejected: dict[str, int]) -> list[tuple[PoseSample, PoseSample]]:
    """Pose pairs as the perception emulator forms them (the same :class:`PosePairer`)."""
    def reject(reason: str) -> None:
        rejected[reason] = rejected.get(reason, 0) + 1

    streams = {'robot': robot, 'obstacle': obstacle}
    pairer = PosePairer(params.pairing, params.max_pair_age, params.velocity_time_constant)
    # Arrival order: by stamp; at equal stamps the obstacle first (the sim publishes it first,
    # and "latest" pairing then pairs equal stamps).
    events = sorted([(int(t), 0, i) for i, t in enumerate(obstacle.t_ns)]
                    + [(int(t), 1, i) for i, t in enumerate(robot.t_ns)])
    # the columns as lists once (a PoseSeries property computes its array on every access)
    lists = {k: (s.valid.tolist(), s.t.tolist(), s.x.tolist(), s.y.tolist(), s.yaw.tolist(),
                 s.vx.tolist(), s.vy.tolist(), s.has_velocity) for k, s in streams.items()}
    out: list[tuple[PoseSample, PoseSample]] = []
    for _, kind, i in events:
        which = 'robot' if kind else 'obstacle'
        series = streams[which]
        valid, t, x, y, yaw, vx, vy, has_velocity = lists[which]
        if not valid[i]:
            reject(f'{which}_invalid')
            continue
        sample = PoseSample(t[i], series.frame_ids[i], x[i], y[i], yaw[i],
                            vx[i] if has_velocity else None, vy[i] if has_velocity else None)
        result = pairer.add(which, sample)
        if isinstance(result, Rejection):
            reject(result.reason)
        elif result is not None:
            out.append(result)
    return out


def _latest_index(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the newest entry of sorted ``times`` at or before each ``t`` (-1: none)."""
    return np.searchsorted(times, t, side='right') - 1


def _truth(robot: PoseSeries, obstacle: PoseSeries, step_ns: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rho, rho_dot, robot x, robot y) at each step from the newest poses at or before it."""
    def at(series: PoseSeries) -> tuple[np.ndarray, np.ndarray]:
        idx = np.clip(_latest_index(series.t_ns, step_ns), 0, None)
        xy = np.stack([series.x[idx], series.y[idx]], axis=-1)
        if series.has_velocity:
            v = np.stack([series.vx[idx], series.vy[idx]], axis=-1)
        else:  # finite differences of the poses, for ground truth only
            t = series.t
            vx = np.gradient(series.x, t) if t.size > 1 else np.zeros_like(t)
            vy = np.gradient(series.y, t) if t.size > 1 else np.zeros_like(t)
            v = np.stack([vx[idx], vy[idx]], axis=-1)
        return xy, v

    rxy, rv = at(robot)
    oxy, ov = at(obstacle)
    geo = los_geometry(rxy, rv, oxy, ov)
    return (np.atleast_1d(geo.rho), np.atleast_1d(geo.rho_dot), rxy[:, 0].copy(),
            rxy[:, 1].copy())


def _metrics(params: RunParameters, t: np.ndarray, rho: np.ndarray, rho_dot: np.ndarray,
             u_ca: np.ndarray, engaged: np.ndarray, saturated: np.ndarray,
             error: np.ndarray) -> dict[str, Any]:
    return summarize(params.law, t=t, rho=rho, rho_dot=rho_dot, u_ca=u_ca, engaged=engaged,
                     saturated=saturated, tracking_error=error, dt=params.dt)


def evaluate_run(run: RunData, params: RunParameters) -> Evaluation:
    """Re-run perception and avoidance on the bag's poses and compare with what was recorded.

    Needs robot/pose, obstacle/pose and odom (nav_msgs/Odometry); uses cmd_vel and the
    avoidance debug topics when present. A run with several obstacles (the emulator's
    ``obstacle_ids``) is :func:`~.multi.evaluate_multi`.

    Raises:
        BagError: A needed topic is missing or has the wrong type.
    """
    if params.multi:
        from .multi import evaluate_multi
        return evaluate_multi(run, params)
    if (camera_parameters(run) or {}).get('perception_output') == 'multi':
        from .multi import evaluate_multi_camera
        return evaluate_multi_camera(run, params)
    robot = run.poses('robot', 'the offline re-run (robot tracker poses)')
    obstacle = run.poses('obstacle', 'the offline re-run (obstacle tracker poses)')
    odom = _robot_odometry(run)
    has_cmd = run.has('cmd')
    start = time.perf_counter()
    rejected: dict[str, int] = {}
    camera = camera_frames(run, params.lockstep)   # None: a tracker run
    frames = _frames(robot, obstacle, params, rejected) if camera is None else camera.t_ns

    # perception: what each frame releases -----------------------------------------------------
    # (the camera model on every frame at once: bag.perceive, equal to PerceptionModel's
    # frame-by-frame observe; on a camera run, bag.camera_frames)
    if camera is None:
        frame_ns = np.array([round(r.stamp * 1e9) for r, _ in frames], dtype=np.int64)
        frame_meas, measurements = perceive_frames(params.camera, params.seed, frames)
    else:
        frame_ns, frame_meas = camera.t_ns, camera.measurements
        measurements = sum(m is not None for m in frame_meas)

    # when the node steps ---------------------------------------------------------------------
    odom_ns, samples, step_ns = _step_stamps(run, params, odom, frame_ns, has_cmd)
    if not len(frames):
        why = ', '.join(f'{k} {v}' for k, v in sorted(rejected.items())) or 'none rejected'
        raise BagError(f'{run.bag.path}: no perception frame can be formed from '
                       f'{robot.topic} and {obstacle.topic} ({params.pairing} pairing; {why})')
    if step_ns.size == 0:
        raise BagError(f'{run.bag.path}: no control step: no valid {odom.topic} message '
                       + ('with the stamp of a perception frame (lockstep)' if params.lockstep
                          else 'before the recorded commands'))

    # the control loop, step by step ----------------------------------------------------------
    session = AvoidanceSession(params=params.law, controller=params.controller,
                               tracking=params.tracking, mission=params.trajectory,
                               dt=1.0 / params.control_rate,
                               accel_time_constant=params.accel_time_constant,
                               accel_min_dt=params.accel_min_dt)
    n = step_ns.size
    names = ('v', 'omega', 'u_ca', 'u_tr', 'target_x', 'target_y')
    out = {k: np.zeros(n) for k in names}
    engaged = np.zeros(n, dtype=bool)
    mode = np.full(n, int(Mode.WAITING), dtype=np.int8)
    t_steps = np.zeros(n)
    next_odom = 0
    next_frame = 0
    # the columns as lists once: the loop below runs per step on Python numbers
    step_list, odom_list, frame_list = step_ns.tolist(), odom_ns.tolist(), frame_ns.tolist()
    step_t = (None if params.lockstep else seconds(step_ns).tolist())
    rows: list[tuple[int, float, float, float, float, float, float, bool, int]] = []
    for i in range(n):
        ns = step_list[i]
        while next_odom < len(odom_list) and odom_list[next_odom] <= ns:
            session.add_odometry(samples[next_odom])
            next_odom += 1
        pending = None
        while next_frame < len(frame_list) and frame_list[next_frame] <= ns:
            if frame_meas[next_frame] is not None:
                pending = frame_meas[next_frame]
            next_frame += 1
        now = samples[next_odom - 1].stamp if step_t is None else step_t[i]
        t_steps[i] = now
        cmd = session.step(now, pending)
        if cmd.target is None:
            continue  # the node's "no mission trajectory": zero command, Mode.WAITING
        rows.append((i, cmd.v, cmd.omega, cmd.u_ca, cmd.u_tr, *cmd.target, cmd.engaged,
                     int(cmd.mode)))
    if rows:
        at = np.array([r[0] for r in rows], dtype=np.intp)
        for k, name in enumerate(names, start=1):
            out[name][at] = [r[k] for r in rows]
        engaged[at] = [r[7] for r in rows]
        mode[at] = [r[8] for r in rows]
    rho, rho_dot, rx, ry = _truth(robot, obstacle, step_ns)
    error = (np.hypot(out['target_x'] - rx, out['target_y'] - ry) if params.trajectory
             is not None else np.zeros(n))
    saturated = saturated_commands(out['omega'], engaged, params.controller.turn_rate_limit)
    summary = _metrics(params, t_steps, rho, rho_dot, out['u_ca'], engaged, saturated, error)
    loop_time = time.perf_counter() - start
    columns = {'t': t_steps, 't_ns': step_ns, **out, 'engaged': engaged, 'mode': mode,
               'rho': rho, 'rho_dot': rho_dot, 'robot_x': rx, 'robot_y': ry,
               'saturated': saturated}
    recorded, agreement = None, None
    if has_cmd:
        recorded, agreement = _against_recorded(run, params, columns)
    return Evaluation(n, summary['sim_duration'], summary, recorded, agreement, columns,
                      len(frames), measurements, rejected, loop_time,
                      'tracker poses' if camera is None else camera.source)


def _robot_odometry(run: RunData) -> PoseSeries:
    """The robot's odometry the re-run steps with (it must be nav_msgs/Odometry).

    Raises:
        BagError: The topic is missing or has another type.
    """
    run.bag.require(run.topics['odom'], 'the offline re-run (robot odometry)',
                    ('nav_msgs/msg/Odometry',))
    return run.poses('odom', 'the offline re-run (robot odometry)')


def _step_stamps(run: RunData, params: RunParameters, odom: PoseSeries, frame_ns: np.ndarray,
                 has_cmd: bool) -> tuple[np.ndarray, list[OdometrySample], np.ndarray]:
    """When the node steps (see the module), and the valid odometry it steps with.

    Args:
        run: The run.
        params: Its parameters (``lockstep``: one step per frame with odometry of its stamp).
        odom: The robot's odometry.
        frame_ns: Stamps of the perception frames [ns].
        has_cmd: Whether the run recorded commands (their stamps are the steps' otherwise).

    Returns:
        The valid odometry's stamps [ns] and samples, and the steps' stamps [ns] (none before
        the first valid odometry; possibly none at all).
    """
    ok = odom.valid
    odom_ns = odom.t_ns[ok]
    samples = [OdometrySample(*row) for row in zip(odom.t[ok].tolist(), odom.x[ok].tolist(),
                                                  odom.y[ok].tolist(), odom.yaw[ok].tolist(),
                                                  odom.speed[ok].tolist())]
    if params.lockstep:
        step_ns = np.intersect1d(frame_ns, odom_ns)
    elif has_cmd:
        step_ns = np.unique(run.commands()['t_ns'])
    else:
        step_ns = np.unique(odom_ns)
    if odom_ns.size:
        step_ns = step_ns[step_ns >= odom_ns[0]]
    return odom_ns, samples, step_ns


def _against_recorded(run: RunData, params: RunParameters, columns: dict[str, np.ndarray]
                      ) -> tuple[dict[str, Any] | None, dict[str, Any]]:
    """Metrics of the recorded outputs, and how far the re-computed commands are from them."""
    cmd = run.commands()
    rec_ns = cmd['t_ns']
    # The first command of each stamp is the step's (a shutdown zero command may repeat one).
    _, first = np.unique(rec_ns, return_index=True)
    first = np.sort(first)
    debug = {k: run.debug(k)['value'] for k in ('u_ca', 'u_tr', 'engaged') if run.has(k)}
    ours = {int(ns): i for i, ns in enumerate(columns['t_ns'])}
    pairs = [(ours[int(rec_ns[k])], k) for k in first if int(rec_ns[k]) in ours]
    mine = np.array([p[0] for p in pairs], dtype=int)
    theirs = np.array([p[1] for p in pairs], dtype=int)

    def gap(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
        d = np.abs(a - b)
        return {'max': float(d.max()) if d.size else 0.0,
                'rms': float(math.sqrt(np.mean(d * d))) if d.size else 0.0}

    agreement: dict[str, Any] = {
        'recorded_commands': int(rec_ns.size),
        'recorded_steps': int(first.size),
        'recomputed_steps': int(columns['t_ns'].size),
        'compared_steps': len(pairs),
        'only_recorded': int(first.size - len(pairs)),
        'only_recomputed': int(columns['t_ns'].size - len(pairs)),
        'omega': gap(columns['omega'][mine], cmd['omega'][theirs]),
        'v': gap(columns['v'][mine], cmd['v'][theirs]),
    }
    for key in ('u_ca', 'u_tr'):
        if key in debug and debug[key].size == rec_ns.size:
            agreement[key] = gap(columns[key][mine], debug[key][theirs])
    if 'engaged' in debug and debug['engaged'].size == rec_ns.size:
        agreement['engaged_mismatches'] = int(np.count_nonzero(
            columns['engaged'][mine] != debug['engaged'][theirs]))
    if not ({'u_ca', 'engaged'} <= set(debug)) or first.size == 0:
        return None, agreement
    k = first[first < min(debug['u_ca'].size, debug['engaged'].size)]
    step_ns = rec_ns[k]
    t = seconds(step_ns)
    robot, obstacle = run.poses('robot'), run.poses('obstacle')
    rho, rho_dot, rx, ry = _truth(robot, obstacle, step_ns)
    error = np.zeros(t.size)
    if params.trajectory is not None:
        odom_t0 = run.poses('odom').t[0]
        target = params.trajectory.position(t - odom_t0)
        error = np.hypot(target[:, 0] - rx, target[:, 1] - ry)
    engaged = debug['engaged'][k]
    saturated = saturated_commands(cmd['omega'][k], engaged, params.controller.turn_rate_limit)
    recorded = _metrics(params, t, rho, rho_dot, debug['u_ca'][k], engaged, saturated, error)
    return recorded, agreement


def compare_summaries(a: dict[str, Any], b: dict[str, Any], rtol: float = 1e-9,
                      atol: float = 1e-12) -> list[str]:
    """Keys of :data:`SUMMARY_KEYS` on which two summaries differ (floats within tolerance)."""
    out = []
    for key in SUMMARY_KEYS:
        x, y = a.get(key), b.get(key)
        if isinstance(x, bool) or isinstance(y, bool) or isinstance(x, int) and isinstance(
                y, int):
            if x != y:
                out.append(f'{key}: {x} != {y}')
            continue
        fx = math.inf if x is None else float(x)
        fy = math.inf if y is None else float(y)
        if math.isinf(fx) or math.isinf(fy):
            if fx != fy:
                out.append(f'{key}: {x} != {y}')
        elif not math.isclose(fx, fy, rel_tol=rtol, abs_tol=atol):
            out.append(f'{key}: {x} != {y}')
    return out
