"""The closed-loop demo: sim, perception_emulator and avoidance as separate processes over DDS.

``python -m loom_avoid_ros demo --scenario FILE --out DIR`` runs a scenario to its end and
writes ``DIR/summary.json`` (and the nodes' logs and params file) next to the bag.
``--realtime [K]`` runs the sim in real time (K times faster than the wall clock, default 1)
with its live view (sim/markers, sim/path) for RViz or Foxglove, and the perception emulator
and the avoidance node on their timers instead of in lockstep (docs/sim.md).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from .core.errors import LoomAvoidError
from .core.metrics import json_safe
from .core.scenario import load_scenario, resolve_scenario
from .launcher import ProcessGroup, multi_obstacle_topics, node_parameters, write_params_file

__all__ = ['run_loop', 'realtime_parameters', 'SUMMARY_FILE', 'VIEW_TOPICS']

SUMMARY_FILE = 'summary.json'
VIEW_TOPICS = ('sim/markers', 'sim/path')
"""The sim's live-view topics (recorded too in a real-time demo)."""


def realtime_parameters(params: dict[str, dict[str, Any]], rate_factor: float
                        ) -> dict[str, dict[str, Any]]:
    """Turn the lockstep parameters of :func:`~.launcher.node_parameters` into real time.

    The sim runs ``mode: realtime`` at ``rate_factor``; perception_emulator and avoidance
    leave lockstep (they run on their timers, on the sim's /clock). Changes ``params`` in
    place and returns it.

    Raises:
        LoomAvoidError: ``rate_factor`` is not a positive finite number.
    """
    if not (math.isfinite(rate_factor) and 0.01 <= rate_factor <= 100.0):
        raise LoomAvoidError(f'realtime rate factor must be in [0.01, 100], got {rate_factor}')
    # the sim takes cmd_vel as the avoidance node sends it, not as the ROS graph lists it: the
    # graph can still hold a publisher of another type whose process has just ended
    cmd_type = params['avoidance'].get('cmd_vel_type', 'twist_stamped')
    params['sim'].update(mode='realtime', rate_factor=float(rate_factor),
                         cmd_vel_type=cmd_type)
    params['perception_emulator']['lockstep'] = False
    params['avoidance']['lockstep'] = False
    # the lockstep loop's lighter publishing off: the nodes' defaults, as on a robot
    params['perception_emulator'].pop('value_topics', None)
    for key in ('marker_rate', 'debug_topics'):
        params['avoidance'].pop(key, None)
    return params


def run_loop(scenario_name: str, out_dir: Path, *, record: bool = False,
             trace: bool = False, env: dict[str, str] | None = None,
             timeout: float | None = None, executor: str = 'events',
             rate_factor: float | None = None,
             perception: str | None = None, robot_topics: bool = False) -> dict[str, Any]:
    """Run the ROS loop for a scenario; return the summary (also written to ``out_dir``).

    Args:
        scenario_name: Scenario file or shipped name.
        out_dir: Folder for summary.json, params.yaml, the logs (and the bag, the trace).
        record: Also record the run to ``out_dir/bag`` (MCAP).
        trace: Also write the sim's per-step record to ``out_dir/trace.npz``.
        env: Environment of the node processes (default: this process's).
        timeout: Wall-clock limit of the whole run [s] (default: generous for the scenario).
        executor: rclpy executor of the nodes (``events`` or ``single_threaded``).
        rate_factor: Run the sim in real time, this many sim seconds per wall second
            (None: lockstep, the deterministic default).
        perception: ``tracker`` (perception_emulator) or ``camera`` (rendered images and
            camera_perception; lockstep only); None: camera if the scenario has a ``camera:``
            section.
        robot_topics: Lockstep: publish what the nodes publish on a robot (the emulator's
            perception/los, los_rate, loom; the avoidance node's avoidance/u_ca, u_tr,
            engaged, target) instead of the lockstep loop's lighter set (one
            avoidance/debug array per command); the commands are the same. The sample bags
            are recorded so.

    Raises:
        LoomAvoidError: A node failed to start, died, or the run timed out.
    """
    path = resolve_scenario(scenario_name)
    scenario = load_scenario(path)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary_path = out_dir / SUMMARY_FILE
    summary_path.unlink(missing_ok=True)
    params = node_parameters(scenario, path.resolve(), summary_path=str(summary_path),
                             trace_path=str(out_dir / 'trace.npz') if trace else '',
                             expected_subscribers=2 if record else 1,
                             recorder_node='recorder' if record else '', executor=executor)
    from .camera_launch import PERCEPTION_NODES, camera_parameters, camera_topics
    from .core.camera_estimation import perception_source
    source = perception_source(scenario, perception)[0]
    if source == 'camera':
        if rate_factor is not None:
            raise LoomAvoidError('--perception camera runs in lockstep only (no --realtime)')
        params = camera_parameters(scenario, params, compressed=record)
    else:
        params['sim']['perception'] = 'tracker'  # even if the scenario has a camera: section
    if rate_factor is not None:
        realtime_parameters(params, rate_factor)
    elif robot_topics:
        params['perception_emulator'].pop('value_topics', None)
        params['avoidance'].pop('debug_topics', None)
    params_file = write_params_file(out_dir / 'params.yaml', params)
    violations = scenario.params.violations()
    if violations:
        # a simulation may study unproven gains; the avoidance node then runs with
        # allow_unproven_gains and warns too -- say it here as well, where the user looks
        print(f"warning: {scenario.source}: the gains violate the theorem's sufficient "
              'conditions; running anyway (allow_unproven_gains):\n  '
              + '\n  '.join(violations), file=sys.stderr)
    ros_args = ['--ros-args', '--params-file', str(params_file)]
    start = time.perf_counter()
    limit = timeout if timeout is not None else 60.0 + (
        0.05 * scenario.steps if rate_factor is None
        else 2.0 * scenario.duration / rate_factor)
    with ProcessGroup() as group:
        if record:
            from .bag.record import LOOP_TOPICS, recorder_arguments
            topics = None if rate_factor is None else [*LOOP_TOPICS, *VIEW_TOPICS]
            if source == 'camera':
                topics = [*LOOP_TOPICS, *camera_topics(scenario)]
            if multi_obstacle_topics(scenario):  # several obstacles: theirs too
                topics = [*(topics or LOOP_TOPICS), *multi_obstacle_topics(scenario)]
            group.start('recorder', 'recorder',
                        recorder_arguments(out_dir / 'bag', params_file=params_file,
                                           topics=topics, executor=executor),
                        out_dir / 'recorder.log', env)
        node = PERCEPTION_NODES[source]
        group.start(node, node, ros_args, out_dir / f'{node}.log', env)
        group.start('avoidance', 'avoidance', ros_args, out_dir / 'avoidance.log', env)
        group.start('sim', 'sim', ros_args, out_dir / 'sim.log', env)
        status = group.wait('sim', limit)
        statuses = group.stop_all()
    if not summary_path.exists():
        raise LoomAvoidError(f'sim exited with status {status} and wrote no summary; see '
                             f'{out_dir / "sim.log"}')
    summary = json.loads(summary_path.read_text())
    summary['wall_time'] = time.perf_counter() - start
    summary['scenario'] = scenario.name
    summary['exit_status'] = statuses
    if record and statuses.get('recorder', 0) != 0:
        raise LoomAvoidError(f'recorder exited with status {statuses["recorder"]}; see '
                             f'{out_dir / "recorder.log"}')
    summary_path.write_text(json.dumps(json_safe(summary), indent=2) + '\n')
    return summary
