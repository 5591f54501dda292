"""What a campaign samples and runs: settings, gains and the controllers compared."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..core.config import load_law
from ..core.controller import PRESETS, ControllerConfig
from ..core.errors import ParameterError
from ..core.params import AvoidanceParams
from ..core.tracking import TrackingGains
from . import ALL_FAMILIES, CONTROLLERS, FAMILIES

__all__ = ['HYSTERESIS', 'CampaignSettings', 'Law', 'load_law_parts', 'controller_configs',
           'controller_dict']

HYSTERESIS = PRESETS['hysteresis']
"""The ``hysteresis`` controller: the nodes' default tuning of 2026-12 (engage at TTC <= 8 s,
release once TTC > 16 s has held 1 s, held side faded over 0.3 rad, V_r,max while engaged,
4 rad/s saturation), spelled out so it stays fixed when the nodes' defaults change."""


@dataclass(frozen=True)
class CampaignSettings:
    """What a campaign samples and runs.

    Attributes:
        seed: Campaign seed; every encounter's own seed derives from it.
        n: Encounters per family.
        families: Families to run (default: the single-obstacle ones; :data:`ALL_FAMILIES`
            adds those with several obstacles).
        duration: Simulated time per encounter [s].
        control_rate: Control rate [Hz] (zero-order hold between steps).
        mission_speed: Speed of the virtual target along the path [m/s].
        speed_min: Lowest obstacle speed swept [m/s] (the highest is V_o,max).
        miss_max: Aim offsets are swept in [-miss_max, miss_max] [m].
        t_conflict: Range of conflict times swept [s] (how soon the obstacle would hit);
            raised where needed so the obstacle starts ``start_range_min`` away.
        start_range_min: Smallest initial range [m] (beyond the largest avoidance set).
        perception: Camera realism overrides (PerceptionConfig fields).
        params_file: Gains (ROS params file or plain mapping); None: the paper's.
        controllers: Controllers to run (subset of :data:`CONTROLLERS`).
        rejoin_tolerance: Tracking error counted as back on the mission [m].
        ideal_check: Re-run counterexamples with ideal actuators (500 Hz, no limits).
    """

    seed: int = 1
    n: int = 200
    families: tuple[str, ...] = FAMILIES
    duration: float = 30.0
    control_rate: float = 50.0
    mission_speed: float = 0.4
    speed_min: float = 0.1
    miss_max: float = 1.0
    t_conflict: tuple[float, float] = (3.0, 10.0)
    start_range_min: float = 2.5
    perception: Mapping[str, float] = field(default_factory=dict)
    params_file: str | None = None
    controllers: tuple[str, ...] = CONTROLLERS
    rejoin_tolerance: float = 0.5
    ideal_check: bool = True

    def __post_init__(self) -> None:
        unknown = [f for f in self.families if f not in ALL_FAMILIES]
        if unknown or not self.families:
            raise ParameterError('family', f'unknown family {(unknown or ["(none)"])[0]!r} '
                                           f'(known: {", ".join(ALL_FAMILIES)}, all)')
        bad = [c for c in self.controllers if c not in CONTROLLERS]
        if bad or not self.controllers:
            raise ParameterError('controllers', f'unknown controller {(bad or ["(none)"])[0]!r}'
                                                f' (known: {", ".join(CONTROLLERS)})')
        if not (isinstance(self.n, int) and self.n >= 1):
            raise ParameterError('n', f'must be a positive integer, got {self.n!r}')
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ParameterError('seed', f'must be an integer >= 0, got {self.seed!r}')
        for name in ('duration', 'control_rate', 'mission_speed', 'rejoin_tolerance'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(name, f'must be positive, got {value!r}')
        for name, unit in (('speed_min', 'm/s'), ('start_range_min', 'm'), ('miss_max', 'm')):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f'must be >= 0 {unit}, got {value!r}')
        lo, hi = self.t_conflict
        if not (0.0 < lo <= hi < self.duration):
            raise ParameterError('t_conflict', f'need 0 < low <= high < duration, got '
                                               f'{self.t_conflict!r}')

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly copy."""
        out = dataclasses.asdict(self)
        out['perception'] = dict(self.perception)
        out['families'] = list(self.families)
        out['controllers'] = list(self.controllers)
        out['t_conflict'] = list(self.t_conflict)
        return out

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any]) -> CampaignSettings:
        """Inverse of :meth:`as_dict`."""
        values = dict(raw)
        for key in ('families', 'controllers', 't_conflict'):
            values[key] = tuple(values[key])
        return cls(**values)


@dataclass(frozen=True)
class Law:
    """The gains a campaign runs with: law parameters, node controller, tracking gains.

    Attributes:
        params: Law parameters.
        controller: The controller the nodes run with these gains.
        tracking: Tracking gains.
        source: Where they came from (a file name or "paper's defaults").
    """

    params: AvoidanceParams
    controller: ControllerConfig
    tracking: TrackingGains
    source: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description (the document's ``gains``)."""
        return {'source': self.source, 'params': self.params.as_dict(),
                'conditions': [c.describe() for c in self.params.conditions()],
                'conditions_hold': not self.params.violations(),
                'u_bound_as_printed': _rounded(self.params.u_max_bound()),
                'tracking': dataclasses.asdict(self.tracking),
                'controller': controller_dict(self.controller)}

    @classmethod
    def from_dict(cls, gains: Mapping[str, Any]) -> Law:
        """Inverse of :meth:`as_dict` (a saved document needs no params file to re-render)."""
        return cls(AvoidanceParams(**gains['params']),
                   ControllerConfig(**gains['controller']),
                   TrackingGains(**gains['tracking']), str(gains['source']))


def _rounded(value: float) -> float | None:
    return float(f'{value:.6g}') if math.isfinite(value) else None


def load_law_parts(params_file: str | None) -> Law:
    """Gains from a params file (see ``core.config.load_law``), or the paper's defaults."""
    if params_file is None:
        return Law(AvoidanceParams(), ControllerConfig(), TrackingGains(), "paper's defaults")
    params, controller, tracking, _ = load_law(params_file)
    return Law(params, controller, tracking, str(params_file))


def controller_configs(node: ControllerConfig) -> dict[str, ControllerConfig]:
    """The controller-layer tuning of every controller that runs the law.

    ``paper``: eq. ``ca_control`` as printed -- always on, alpha_0 = sign(psi - lambda) every
    step, no side hold, the tracking law's speed; only the robot's turn-rate saturation is kept.
    ``node``: what the avoidance node runs (its defaults, or the params file's).
    ``hysteresis``: :data:`HYSTERESIS` whatever the node runs. ``none`` runs the node's tuning
    with avoidance disabled.
    """
    paper = node.replace(engagement='always', side_rule='raw', side_fade=0.0,
                         speed_policy='tracking', release_hold=0.0)
    return {'none': node, 'paper': paper, 'node': node, 'hysteresis': HYSTERESIS}


def controller_dict(cfg: ControllerConfig) -> dict[str, Any]:
    """A controller tuning as plain values (enums by their value)."""
    out = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        out[f.name] = value.value if hasattr(value, 'value') else value
    return out
