"""The closed-loop demo: sim, perception_emulator and avoidance as separate processes over DDS.

``python -m loom_avoid_ros demo --scenario FILE --out DIR`` runs a scenario to its end and
writes ``DIR/summary.json`` (and the nodes' logs and params file) next to the bag.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from .core.errors import LoomAvoidError
from .core.metrics import json_safe
from .core.scenario import load_scenario, resolve_scenario
from .launcher import ProcessGroup, node_parameters, write_params_file

__all__ = ['run_loop', 'SUMMARY_FILE']

SUMMARY_FILE = 'summary.json'


def run_loop(scenario_name: str, out_dir: Path, *, record: bool = False,
             trace: bool = False, env: dict[str, str] | None = None,
             timeout: float | None = None, executor: str = 'events',
             perception: str | None = None) -> dict[str, Any]:
    """Run the ROS loop for a scenario; return the summary (also written to ``out_dir``).

    Args:
        scenario_name: Scenario file or shipped name.
        out_dir: Folder for summary.json, params.yaml, the logs (and the bag, the trace).
        record: Also record the run to ``out_dir/bag`` (MCAP).
        trace: Also write the sim's per-step record to ``out_dir/trace.npz``.
        env: Environment of the node processes (default: this process's).
        timeout: Wall-clock limit of the whole run [s] (default: generous for the scenario).
        executor: rclpy executor of the nodes (``events`` or ``single_threaded``).
        perception: ``tracker`` (perception_emulator) or ``camera`` (rendered images and
            camera_perception); None: camera if the scenario has a ``camera:`` section.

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
                             expected_subscribers=2 if record else 1, executor=executor)
    from .camera_launch import PERCEPTION_NODES, camera_parameters, camera_topics
    from .core.camera_estimation import perception_source
    source = perception_source(scenario, perception)[0]
    if source == 'camera':
        params = camera_parameters(scenario, params, compressed=record)
    else:
        params['sim']['perception'] = 'tracker'  # even if the scenario has a camera: section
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
    limit = timeout if timeout is not None else 60.0 + 0.05 * scenario.steps
    with ProcessGroup() as group:
        if record:
            from .bag.record import LOOP_TOPICS, recorder_arguments
            topics = None if source == 'tracker' else [*LOOP_TOPICS, *camera_topics(scenario)]
            group.start('recorder', 'recorder',
                        recorder_arguments(out_dir / 'bag', params_file=params_file,
                                           topics=topics),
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
