"""Pairing the robot's and the obstacle's tracker samples into camera frames.

The perception emulator node and the offline ``evaluate`` both form frames with
:class:`PosePairer`, so a bag re-run sees exactly the frames the node saw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .errors import ParameterError
from .perception import VelocityEstimator

__all__ = ['PoseSample', 'Rejection', 'PosePairer', 'PAIRINGS']

PAIRINGS = ('latest', 'exact')
"""latest: each robot sample pairs with the newest obstacle sample within ``max_pair_age``,
extrapolated to the robot's stamp; exact: only samples with equal stamps pair."""


@dataclass(frozen=True)
class PoseSample:
    """A tracker sample in its world frame (SI units).

    Attributes:
        stamp: Time of the pose [s].
        frame_id: World frame of the pose.
        x: Position x [m].
        y: Position y [m].
        yaw: Heading [rad].
        vx: World-frame velocity x [m/s]; None when the tracker gives no velocity.
        vy: World-frame velocity y [m/s]; None likewise.
    """

    stamp: float
    frame_id: str
    x: float
    y: float
    yaw: float
    vx: float | None = None
    vy: float | None = None


@dataclass(frozen=True)
class Rejection:
    """Why a sample did not make a frame (counted and logged by the caller).

    Attributes:
        reason: Short key, e.g. ``robot_stamp_not_increasing``.
        detail: Human-readable detail.
    """

    reason: str
    detail: str = ''


class PosePairer:
    """Turns two tracker streams into (robot, obstacle) pairs at strictly increasing stamps.

    Samples without a velocity get one from :class:`VelocityEstimator` (the first sample of
    such a stream only primes it). A sample whose stamp does not increase is rejected.
    ``exact`` pairing keeps the last ``backlog`` unpaired samples of each stream, so a pair
    still forms when the two streams' messages of one instant arrive interleaved with the
    next instant's.

    Args:
        pairing: One of :data:`PAIRINGS`.
        max_pair_age: ``latest`` pairing: largest stamp difference of a pair [s].
        velocity_time_constant: Low-pass time constant of estimated velocities [s].

    Raises:
        ParameterError: An unknown pairing or a negative age.
    """

    def __init__(self, pairing: str = 'latest', max_pair_age: float = 0.1,
                 velocity_time_constant: float = 0.1, backlog: int = 64) -> None:
        if pairing not in PAIRINGS:
            raise ParameterError('pairing', f'{pairing!r} is not one of {", ".join(PAIRINGS)}')
        if not (math.isfinite(max_pair_age) and max_pair_age >= 0.0):
            raise ParameterError('max_pair_age', f'must be >= 0 s, got {max_pair_age!r}')
        self.pairing = pairing
        self.max_pair_age = max_pair_age
        self._latest: dict[str, PoseSample | None] = {'robot': None, 'obstacle': None}
        self._velocity = {k: VelocityEstimator(velocity_time_constant) for k in self._latest}
        self._last_frame = -math.inf
        self._backlog = backlog
        self._unpaired: dict[str, dict[float, PoseSample]] = {'robot': {}, 'obstacle': {}}

    def latest(self, which: str) -> PoseSample | None:
        """The newest accepted sample of ``which`` (``robot`` or ``obstacle``)."""
        return self._latest[which]

    def add(self, which: str, sample: PoseSample
            ) -> tuple[PoseSample, PoseSample] | Rejection | None:
        """Add a sample of ``which``; return the frame it completes, a rejection, or None."""
        previous = self._latest[which]
        if previous is not None and sample.stamp <= previous.stamp:
            return Rejection(f'{which}_stamp_not_increasing',
                             f'{sample.stamp:.9f} after {previous.stamp:.9f}')
        if sample.vx is None:
            v = self._velocity[which].update(sample.stamp, (sample.x, sample.y))
            if v is not None:
                sample = replace(sample, vx=float(v[0]), vy=float(v[1]))
        self._latest[which] = sample
        if self.pairing == 'exact':
            if sample.vx is None:
                return None
            other = 'obstacle' if which == 'robot' else 'robot'
            match = self._unpaired[other].pop(sample.stamp, None)
            if match is None:
                pending = self._unpaired[which]
                pending[sample.stamp] = sample
                while len(pending) > self._backlog:
                    pending.pop(next(iter(pending)))
                return None
            # the instant is complete: older unpaired samples can never pair any more
            for stream in self._unpaired.values():
                for stamp in [t for t in stream if t < sample.stamp]:
                    del stream[stamp]
            robot, obstacle = (sample, match) if which == 'robot' else (match, sample)
        else:
            robot, obstacle = self._latest['robot'], self._latest['obstacle']
            if robot is None or obstacle is None or robot.vx is None or obstacle.vx is None:
                return None
            if which != 'robot':
                return None
            age = robot.stamp - obstacle.stamp
            if abs(age) > self.max_pair_age:
                return Rejection('pair_too_old', f'obstacle pose {age:.3f} s from robot pose')
            # extrapolate the obstacle to the robot's stamp (constant velocity over <= age)
            obstacle = replace(obstacle, stamp=robot.stamp, x=obstacle.x + obstacle.vx * age,
                               y=obstacle.y + obstacle.vy * age)
        if robot.frame_id != obstacle.frame_id:
            return Rejection('frame_mismatch', f'robot in {robot.frame_id!r}, obstacle in '
                                               f'{obstacle.frame_id!r}')
        if robot.stamp <= self._last_frame:
            return None
        self._last_frame = robot.stamp
        return robot, obstacle
