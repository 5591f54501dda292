"""Bags of runs with several obstacles: their streams, and the offline re-run of them.

A multi-obstacle run (the emulator's ``obstacle_ids`` has more than one id) records every
obstacle's tracker topic (``obstacle_topics``, the sim's ``obstacles/<name>/pose``), the
measurements of all obstacles on ``perception/multi`` (sensor_msgs/JointState: name = id,
position = LOS angle, velocity = LOS rate, effort = loom) and ``ground_truth/ranges``.

:func:`evaluate_multi` is :func:`~.evaluate.evaluate_run` for such a bag, with the nodes'
code: frames from :class:`~loom_avoid_ros.core.multi_pairing.MultiPosePairer` (the emulator's
pairing), the camera model of every obstacle
(:class:`~loom_avoid_ros.core.perception.MultiPerception`, the run's seed), and the node's
:class:`~loom_avoid_ros.core.session.AvoidanceSession` with the run's ``selection.*`` rule,
which gets each step's measurements of every obstacle (possibly none) as the node does.
Ground truth (``rho_min``, ``tau_min``, ``entered_anti_target``, ``collided``, and
``per_obstacle``) is over every obstacle, as the sim's summary.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..core.controller import Mode
from ..core.errors import BagError
from ..core.metrics import obstacle_summaries, saturated_commands, summarize
from ..core.multi_pairing import MultiFrame, MultiPosePairer
from ..core.node_params import MULTI_PERCEPTION_TOPIC
from ..core.pairing import PoseSample
from ..core.perception import Measurement, MultiPerception
from ..core.session import AvoidanceSession
from .data import PoseSeries, RunData, RunParameters, _ns, _poses, seconds
from .read import absolute_topic

__all__ = ['resolve_topic', 'obstacle_poses', 'multi_perception', 'has_multi_perception',
           'is_multi_bag', 'evaluate_multi', 'evaluate_multi_camera']

_SAFETY = ('rho_min', 'tau_min', 'entered_anti_target', 'collided')


def resolve_topic(run: RunData, topic: str) -> str:
    """A relative topic of the run's parameters in the bag's namespace (robot/pose's)."""
    if topic.startswith('/'):
        return topic
    robot = run.topics['robot']
    ns = robot[:-len('/robot/pose')] if robot.endswith('/robot/pose') else ''
    return ns + absolute_topic(topic)


def obstacle_poses(run: RunData, params: RunParameters, purpose: str = 'the obstacles'
                   ) -> dict[str, PoseSeries]:
    """Every obstacle's tracker stream (the run's ``obstacle_ids`` / ``obstacle_topics``).

    One obstacle: ``{id: run.poses('obstacle')}`` (the ``obstacle`` key's topic, which
    ``--map`` may override).
    """
    if not params.multi:
        return {params.obstacle_ids[0]: run.poses('obstacle', purpose)}
    out = {}
    for obstacle_id, topic in zip(params.obstacle_ids, params.obstacle_topics):
        key = f'obstacle:{obstacle_id}'
        if key not in run._cache:
            run._cache[key] = _poses(run.bag, resolve_topic(run, topic), purpose)
        out[obstacle_id] = run._cache[key]
    return out


def multi_perception(run: RunData) -> dict[str, dict[str, np.ndarray]]:
    """perception/multi per obstacle id: t_ns, los [rad], los_rate [rad/s], loom [1/s].

    Raises:
        BagError: The topic is missing or has another type.
    """
    if 'multi_perception' not in run._cache:
        topic = resolve_topic(run, MULTI_PERCEPTION_TOPIC)
        run.bag.require(topic, 'the recorded perception', ('sensor_msgs/msg/JointState',))
        rows: dict[str, list[tuple[int, float, float, float]]] = {}
        for m in run.bag.decode(topic):
            ns = _ns(m.header.stamp)
            for name, a, b, c in zip(m.name, m.position, m.velocity, m.effort):
                rows.setdefault(str(name), []).append((ns, float(a), float(b), float(c)))
        run._cache['multi_perception'] = {
            name: {'t_ns': np.array([r[0] for r in v], dtype=np.int64),
                   'los': np.array([r[1] for r in v], dtype=float),
                   'los_rate': np.array([r[2] for r in v], dtype=float),
                   'loom': np.array([r[3] for r in v], dtype=float)}
            for name, v in rows.items()}
    return run._cache['multi_perception']


def is_multi_bag(run: RunData) -> bool:
    """A bag of several obstacles: no ``obstacle`` topic, but ``obstacles/<name>/pose`` ones."""
    if run.bag.has(run.topics['obstacle']):
        return False
    prefix = resolve_topic(run, 'obstacles/')
    return any(t.startswith(prefix) for t in run.bag.topics)


def has_multi_perception(run: RunData) -> bool:
    """Whether the bag has the several-obstacle perception topic."""
    return run.bag.has(resolve_topic(run, MULTI_PERCEPTION_TOPIC))


def _sample(series: PoseSeries, i: int) -> PoseSample:
    has_v = series.has_velocity
    return PoseSample(float(series.t[i]), series.frame_ids[i], float(series.x[i]),
                      float(series.y[i]), float(series.yaw[i]),
                      float(series.vx[i]) if has_v else None,
                      float(series.vy[i]) if has_v else None)


def _frames(robot: PoseSeries, obstacles: dict[str, PoseSeries], params: RunParameters,
            rejected: dict[str, int]) -> list[MultiFrame]:
    """Frames as the emulator forms them: by stamp, at equal stamps the obstacles first."""
    pairer = MultiPosePairer(tuple(obstacles), params.pairing, params.max_pair_age,
                             params.velocity_time_constant)
    events = [(int(t), 1, 0, i) for i, t in enumerate(robot.t_ns)]
    for j, series in enumerate(obstacles.values()):
        events += [(int(t), 0, j, i) for i, t in enumerate(series.t_ns)]
    events.sort()
    ids = list(obstacles)
    valid = {'robot': robot.valid}
    valid.update({k: s.valid for k, s in obstacles.items()})
    out: list[MultiFrame] = []
    for _, kind, j, i in events:
        name = 'robot' if kind else ids[j]
        series = robot if kind else obstacles[name]
        if not valid[name][i]:
            key = 'robot' if kind else 'obstacle'
            rejected[f'{key}_invalid'] = rejected.get(f'{key}_invalid', 0) + 1
            continue
        sample = _sample(series, i)
        frames, rejections = (pairer.add_robot(sample) if kind
                              else pairer.add_obstacle(name, sample))
        for r in rejections:
            rejected[r.reason] = rejected.get(r.reason, 0) + 1
        out.extend(frames)
    return out


def _perceive(params: RunParameters, frames: list[MultiFrame]
              ) -> tuple[list[list[Measurement]], int]:
    """Per frame the valid measurements it releases (every obstacle), and how many in all."""
    model = MultiPerception(params.camera, params.obstacle_ids, params.seed)
    nan = (math.nan, math.nan)
    out = []
    count = 0
    for f in frames:
        r = f.robot
        poses = [((o.x, o.y), (o.vx, o.vy)) if (o := f.obstacles.get(i)) is not None
                 else (nan, nan) for i in params.obstacle_ids]
        valid = [m.scalar() for m in model.observe(r.stamp, (r.x, r.y), (r.vx, r.vy), r.yaw,
                                                   poses) if bool(m.valid)]
        count += len(valid)
        out.append(valid)
    return out, count


def evaluate_multi_camera(run: RunData, params: RunParameters) -> Any:
    """:func:`evaluate_multi` of a camera run with several obstacles (``perception_output``).

    A camera_perception run with ``perception_output: multi``: the measurements are the
    camera pipeline re-run from the recorded images with the blob tracker
    (:mod:`.camera_frames`); the obstacles' ground-truth poses are the sim's
    ``obstacles/<name>/pose``, named by the recorded scenario.

    Raises:
        BagError: No recorded images, or no recorded scenario with several obstacles.
    """
    import dataclasses

    from ..core.node_params import obstacle_pose_topics
    from ..core.scenario import scenario_from_mapping
    from .camera_frames import camera_frames

    camera = camera_frames(run, params.lockstep)
    if camera is None or camera.source != 'camera images':
        raise BagError(f'{run.bag.path}: a camera run with several obstacles is re-run from '
                       'its images; the bag has none')
    import yaml
    try:
        names = scenario_from_mapping(yaml.safe_load(params.scenario_text)).obstacle_names
    except Exception as exc:  # noqa: BLE001 - any unreadable scenario: the same answer
        raise BagError(f'{run.bag.path}: the obstacles of a camera run with several obstacles '
                       f'are named by its recorded scenario, which cannot be read: '
                       f'{exc}') from None
    params = dataclasses.replace(params, obstacle_ids=tuple(names),
                                 obstacle_topics=obstacle_pose_topics(names))
    return evaluate_multi(run, params, camera)


def evaluate_multi(run: RunData, params: RunParameters, camera: Any = None) -> Any:
    """:func:`~.evaluate.evaluate_run` of a bag with several obstacles (see the module).

    Args:
        run: The bag.
        params: The run's parameters.
        camera: A camera run's re-run frames (:class:`~.camera_frames.CameraFrames` of track
            measurements); None: the emulator re-run on the tracker poses.

    Raises:
        BagError: A needed topic is missing or has the wrong type.
    """
    from .evaluate import (Evaluation, _against_recorded, _robot_odometry, _step_stamps,
                           _truth)

    robot = run.poses('robot', 'the offline re-run (robot tracker poses)')
    obstacles = obstacle_poses(run, params, 'the offline re-run (obstacle tracker poses)')
    odom = _robot_odometry(run)
    has_cmd = run.has('cmd')
    start = time.perf_counter()
    rejected: dict[str, int] = {}
    if camera is not None:
        frames = camera.measurements
        frame_ns, frame_meas = camera.t_ns, camera.measurements
        measurements = sum(len(m) for m in frame_meas)
    else:
        frames = _frames(robot, obstacles, params, rejected)
        frame_ns = np.array([round(f.robot.stamp * 1e9) for f in frames], dtype=np.int64)
        frame_meas, measurements = _perceive(params, frames)
    if not len(frames):
        raise BagError(f'{run.bag.path}: no perception frame can be formed from '
                       f'{robot.topic} and the {len(obstacles)} obstacle topics')
    odom_ns, samples, step_ns = _step_stamps(run, params, odom, frame_ns, has_cmd)
    if step_ns.size == 0:
        raise BagError(f'{run.bag.path}: no control step (no valid {odom.topic} message at '
                       'a perception frame or before the recorded commands)')
    session = AvoidanceSession(params=params.law, controller=params.controller,
                               tracking=params.tracking, mission=params.trajectory,
                               dt=1.0 / params.control_rate,
                               accel_time_constant=params.accel_time_constant,
                               accel_min_dt=params.accel_min_dt, selection=params.selection)
    n = step_ns.size
    out = {k: np.zeros(n) for k in ('v', 'omega', 'u_ca', 'u_tr', 'target_x', 'target_y')}
    engaged = np.zeros(n, dtype=bool)
    mode = np.full(n, int(Mode.WAITING), dtype=np.int8)
    t_steps = np.zeros(n)
    next_odom = next_frame = 0
    for i in range(n):
        ns = int(step_ns[i])
        while next_odom < odom_ns.size and odom_ns[next_odom] <= ns:
            session.add_odometry(samples[next_odom])
            next_odom += 1
        pending: list[Measurement] = []
        while next_frame < frame_ns.size and frame_ns[next_frame] <= ns:
            pending.extend(frame_meas[next_frame])
            next_frame += 1
        now = (samples[next_odom - 1].stamp if params.lockstep
               else float(seconds(np.array([ns]))[0]))
        t_steps[i] = now
        cmd = session.step(now, measurements=pending)
        if cmd.target is None:
            continue
        out['v'][i], out['omega'][i] = cmd.v, cmd.omega
        out['u_ca'][i], out['u_tr'][i] = cmd.u_ca, cmd.u_tr
        out['target_x'][i], out['target_y'][i] = cmd.target
        engaged[i] = cmd.engaged
        mode[i] = int(cmd.mode)
    truths = [_truth(robot, series, step_ns) for series in obstacles.values()]
    rho = np.stack([g[0] for g in truths], axis=-1)
    rho_dot = np.stack([g[1] for g in truths], axis=-1)
    rx, ry = truths[0][2], truths[0][3]
    error = (np.hypot(out['target_x'] - rx, out['target_y'] - ry) if params.trajectory
             is not None else np.zeros(n))
    saturated = saturated_commands(out['omega'], engaged, params.controller.turn_rate_limit)
    summary = summarize(params.law, t=t_steps, rho=rho, rho_dot=rho_dot, u_ca=out['u_ca'],
                        engaged=engaged, saturated=saturated, tracking_error=error,
                        dt=params.dt)
    names = tuple(obstacles)
    summary['per_obstacle'] = obstacle_summaries(params.law, names, rho, rho_dot)
    loop_time = time.perf_counter() - start
    near = np.argmin(rho, axis=-1)
    pick = np.arange(n)
    columns = {'t': t_steps, 't_ns': step_ns, **out, 'engaged': engaged, 'mode': mode,
               'rho': rho[pick, near], 'rho_dot': rho_dot[pick, near], 'robot_x': rx,
               'robot_y': ry, 'saturated': saturated, 'obstacles_rho': rho,
               'obstacles_rho_dot': rho_dot}
    recorded, agreement = None, None
    if has_cmd:
        # the recorded outputs' metrics with the first obstacle's topic, then the safety
        # metrics over every obstacle at the recorded steps (the recorded motion)
        first = RunData(run.bag, {**run.topics, 'obstacle': obstacles[names[0]].topic})
        first._cache.update({k: v for k, v in run._cache.items() if k != 'obstacle'})
        recorded, agreement = _against_recorded(first, params, columns)
        if recorded is not None:
            rec_ns = np.unique(run.commands()['t_ns'])
            rec = [_truth(robot, s, rec_ns) for s in obstacles.values()]
            r2 = np.stack([g[0] for g in rec], axis=-1)
            rd2 = np.stack([g[1] for g in rec], axis=-1)
            again = summarize(params.law, t=seconds(rec_ns), rho=r2, rho_dot=rd2,
                              u_ca=np.zeros(rec_ns.size), engaged=np.zeros(rec_ns.size, bool),
                              saturated=np.zeros(rec_ns.size, bool),
                              tracking_error=np.zeros(rec_ns.size), dt=params.dt)
            recorded.update({k: again[k] for k in _SAFETY})
            recorded['per_obstacle'] = obstacle_summaries(params.law, names, r2, rd2)
    return Evaluation(n, summary['sim_duration'], summary, recorded, agreement, columns,
                      len(frames), measurements, rejected, loop_time,
                      'tracker poses' if camera is None else camera.source)
