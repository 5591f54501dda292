"""Start the nodes of the simulated loop as separate processes, as a launch file would.

No ``launch`` package exists on these machines, so this module does the little a launch file
would: write one params file per run, start every node with the venv's own interpreter (the ROS
wheels need it), stream their logs to files, and stop every process it started -- on success,
on failure, on Ctrl-C and on SIGTERM -- so no process outlives the run. Children also get
SIGTERM if this process dies (PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import ctypes
import dataclasses
import enum
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from .core.errors import LoomAvoidError
from .core.scenario import Scenario
from .core.errors import ParameterError
from .core.node_params import (MULTI_PERCEPTION_TOPIC, max_range_parameter, mission_parameters,
                               obstacle_pose_topics, selection_parameters)

__all__ = ['node_parameters', 'write_params_file', 'NodeProcess', 'ProcessGroup',
           'multi_obstacle_parameters', 'multi_obstacle_topics']

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def _mission(scenario: Scenario) -> dict[str, Any]:
    try:
        return mission_parameters(scenario.trajectory)
    except ParameterError as exc:
        raise LoomAvoidError(f'{scenario.source}: {exc}') from None


def node_parameters(scenario: Scenario, scenario_file: str | Path, *,
                    expected_subscribers: int = 1, recorder_node: str = '',
                    summary_path: str = '', trace_path: str = '', executor: str = 'events'
                    ) -> dict[str, dict[str, Any]]:
    """ROS parameters of sim, perception_emulator and avoidance for a lockstep run.

    With a recorder, pass ``expected_subscribers=2`` and its node name as ``recorder_node``:
    the sim's step 0 then waits until it records every loop topic, so the bag has every step.

    The lockstep loop is a chain of message hops, so it runs on rclpy's EventsExecutor by
    default (measured about twice the steps per second of the SingleThreadedExecutor on these
    machines; ``bench/loop_speed.py``); ``executor='single_threaded'`` is the conservative
    choice.
    """
    # Every field of the scenario's camera, law, controller and tracker, under the same names
    # as the nodes' parameters (a field added to a dataclass reaches the nodes by itself).
    camera = dataclasses.asdict(scenario.perception)
    camera['max_range'] = max_range_parameter(camera['max_range'])
    controller = {k: (v.value if isinstance(v, enum.Enum) else v)
                  for k, v in dataclasses.asdict(scenario.controller).items()}
    params = {
        'sim': {'scenario': str(scenario_file), 'expected_subscribers': expected_subscribers,
                'recorder_node': recorder_node, 'summary_path': summary_path,
                'trace_path': trace_path, 'executor': executor},
        'perception_emulator': {
            'use_sim_time': True, 'lockstep': True, 'pairing': 'exact', 'executor': executor,
            'tracker_qos': 'reliable', 'seed': scenario.seed, 'value_topics': False,
            **camera},
        'avoidance': {
            'use_sim_time': True, 'lockstep': True, 'control_rate': scenario.control_rate,
            'executor': executor,
            'start_armed': True,  # the sim arms itself (a robot config starts disarmed)
            'marker_rate': 0.0,  # no live view in lockstep (as the sim)
            'debug_topics': 'batched',
            'allow_unproven_gains': bool(scenario.params.violations()),
            **scenario.params.as_dict(), **controller,
            **dataclasses.asdict(scenario.tracking),
            'trajectory': _mission(scenario)},
    }
    return multi_obstacle_parameters(scenario, params)


def multi_obstacle_parameters(scenario: Scenario, params: dict[str, dict[str, Any]]
                              ) -> dict[str, dict[str, Any]]:
    """Add what a scenario with several obstacles needs to lockstep ``params`` (in place).

    The emulator tracks every obstacle on the sim's topics (``obstacle_ids``,
    ``obstacle_topics``) and publishes perception/multi; the avoidance node reads it
    (``perception_input: multi``) with the scenario's rule (``selection.*``). One obstacle:
    ``params`` is returned unchanged (the single-obstacle loop, its params file as before).
    """
    names = scenario.obstacle_names
    if len(names) == 1:
        return params
    params['perception_emulator'].update(obstacle_ids=list(names),
                                         obstacle_topics=list(obstacle_pose_topics(names)),
                                         perception_output='multi')
    params['avoidance'].update(perception_input='multi',
                               selection=selection_parameters(scenario.selection))
    return params


def multi_obstacle_topics(scenario: Scenario) -> list[str]:
    """Topics to record beyond the loop's for a scenario with several obstacles (else none)."""
    names = scenario.obstacle_names
    if len(names) == 1:
        return []
    return [*obstacle_pose_topics(names), MULTI_PERCEPTION_TOPIC, 'ground_truth/ranges']


def write_params_file(path: Path, parameters: Mapping[str, Mapping[str, Any]]) -> Path:
    """Write a ROS params file with one ``ros__parameters`` section per node."""
    def clean(value: Any) -> Any:
        if isinstance(value, Mapping):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, float) and math.isinf(value):
            return value  # yaml writes .inf, which rcl reads as a double
        return value

    data = {node: {'ros__parameters': clean(dict(p))} for node, p in parameters.items()}
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
    return path


class NodeProcess:
    """One node started with ``python -m loom_avoid_ros.nodes.<module>``."""

    def __init__(self, module: str, args: Sequence[str], log_path: Path,
                 env: Mapping[str, str] | None = None) -> None:
        self.module = module
        self.log_path = log_path
        self._log = open(log_path, 'wb')  # noqa: SIM115 - closed in stop()
        command = [sys.executable, '-m', f'loom_avoid_ros.nodes.{module}', *args]
        self.process = subprocess.Popen(
            command, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=dict(env) if env is not None else None, start_new_session=True,
            preexec_fn=_die_with_parent)

    @property
    def returncode(self) -> int | None:
        """Exit status, None while running."""
        return self.process.poll()

    def stop(self, grace: float = 5.0) -> int:
        """SIGINT, then SIGKILL after ``grace`` seconds; returns the exit status."""
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                self.process.wait(grace)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        self._log.close()
        return self.process.returncode

    def log_tail(self, lines: int = 15) -> str:
        """The last lines of the node's log."""
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])


class ProcessGroup:
    """Processes that are stopped together; a context manager, also on SIGINT and SIGTERM.

    Inside the ``with`` block SIGINT and SIGTERM only set a flag; :meth:`start`, :meth:`wait`
    and the block's end raise KeyboardInterrupt for it. An exception raised from the signal
    handler itself is lost when the signal lands in a fork handler (``subprocess`` starting a
    node runs logging's): a Ctrl-C while the nodes started was once swallowed that way.
    """

    def __init__(self) -> None:
        self.nodes: dict[str, NodeProcess] = {}
        self._previous_handlers: dict[int, Any] = {}
        self._signalled: int | None = None

    def _raise_if_signalled(self) -> None:
        if self._signalled is not None:
            self._signalled = None
            raise KeyboardInterrupt

    def start(self, name: str, module: str, args: Sequence[str], log_path: Path,
              env: Mapping[str, str] | None = None) -> NodeProcess:
        """Start a node process under ``name``."""
        node = NodeProcess(module, args, log_path, env)
        self.nodes[name] = node
        self._raise_if_signalled()
        return node

    def wait(self, name: str, timeout: float) -> int:
        """Wait for one process to exit; fail early if another one dies first.

        Raises:
            LoomAvoidError: ``timeout`` passed, or another process exited with an error.
        """
        deadline = time.monotonic() + timeout
        target = self.nodes[name]
        while time.monotonic() < deadline:
            self._raise_if_signalled()
            code = target.returncode
            if code is not None:
                return code
            for other, node in self.nodes.items():
                code = node.returncode
                if other != name and code is not None:
                    raise LoomAvoidError(f'{other} exited early with status {code}:\n'
                                         f'{node.log_tail()}')
            time.sleep(0.02)
        raise LoomAvoidError(f'{name} did not finish within {timeout:g} s:\n'
                             f'{target.log_tail()}')

    def stop_all(self) -> dict[str, int]:
        """Stop every process (SIGINT, then SIGKILL), in start order; returns their statuses.

        A recorder started first is stopped first: what the nodes publish on their way out
        (the avoidance node's final zero command) is not in a lockstep bag, whose steps
        ``evaluate`` compares one for one.
        """
        return {name: node.stop() for name, node in self.nodes.items()}

    def __enter__(self) -> ProcessGroup:
        def note(signum: int, frame: Any) -> None:
            self._signalled = signum

        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous_handlers[sig] = signal.signal(sig, note)
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        try:
            self.stop_all()
        finally:
            for sig, handler in self._previous_handlers.items():
                signal.signal(sig, handler)
        if exc_type is None:
            self._raise_if_signalled()
