"""Parameters and topics of the simulated loop on the camera path.

The lockstep loop on the camera path runs sim (rendering images), camera_perception (in place
of perception_emulator) and avoidance (unchanged). :func:`camera_parameters` turns the
parameters of the tracker loop (:func:`~loom_avoid_ros.launcher.node_parameters`) into those.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from .core.camera import CameraConfig
from .core.scenario import Scenario
from .nodes.camera_perception import ESTIMATOR_PARAMETERS, default_camera_names

__all__ = ['camera_parameters', 'camera_topics', 'PERCEPTION_NODES']

PERCEPTION_NODES = {'tracker': 'perception_emulator', 'camera': 'camera_perception'}
"""The node (and module) that produces ``perception`` on each path."""


def camera_parameters(scenario: Scenario, parameters: Mapping[str, Mapping[str, Any]], *,
                      compressed: bool = False) -> dict[str, dict[str, Any]]:
    """The tracker loop's node parameters with camera_perception for perception_emulator.

    Args:
        scenario: The scenario; its ``camera:`` section (default: one 120 deg camera).
        parameters: What :func:`~loom_avoid_ros.launcher.node_parameters` returned.
        compressed: The sim also publishes PNG images (a recorded run).
    """
    out = {k: dict(copy.deepcopy(v)) for k, v in parameters.items()
           if k != 'perception_emulator'}
    config = scenario.camera or CameraConfig()
    tracker = parameters.get('perception_emulator', {})
    fields = {name: getattr(config, name) for name in ESTIMATOR_PARAMETERS}
    out['camera_perception'] = {
        'use_sim_time': True, 'lockstep': True, 'odom_pairing': 'exact',
        'executor': tracker.get('executor', out['sim'].get('executor', 'events')),
        'coast_mode': config.coast_mode, **fields}
    if len(scenario.obstacles) > 1:   # every blob tracked, perception/multi (the emulator's)
        out['camera_perception']['perception_output'] = 'multi'
    out['sim'].update(perception='camera', camera_compressed=compressed)
    return out


def camera_topics(scenario: Scenario) -> list[str]:
    """Topics a recorded camera run adds to the loop's: PNG images, CameraInfo, theta."""
    names = default_camera_names((scenario.camera or CameraConfig()).count)
    return [t for n in names for t in (f'{n}/image_raw/compressed', f'{n}/camera_info')] + [
        'perception/theta', 'diagnostics']
