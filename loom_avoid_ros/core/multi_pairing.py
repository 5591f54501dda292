"""Pairing the robot's tracker samples with several obstacles' into multi-obstacle frames.

One :class:`~.pairing.PosePairer` per obstacle, each fed every robot sample, so every
obstacle is paired by exactly the rules of the single-obstacle emulator. A frame is one robot
stamp and the obstacles paired at it:

* ``exact`` pairing: the frame is complete once every obstacle has a pair at that stamp (the
  simulator stamps all poses of an instant alike); when a later frame completes first, the
  older incomplete ones can never complete and are dropped (:attr:`MultiPosePairer.dropped`).
* ``latest`` pairing: every robot sample makes a frame with the obstacles that paired with it
  (an obstacle whose newest pose is too old is left out, with the pairer's rejection).

The perception emulator node and ``bag evaluate`` both use :class:`MultiPosePairer`, so a bag
re-run sees the frames the node saw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import ParameterError
from .pairing import PosePairer, PoseSample, Rejection

__all__ = ['MultiFrame', 'MultiPosePairer']


@dataclass(frozen=True)
class MultiFrame:
    """The robot's sample and the obstacles paired with it at its stamp.

    Attributes:
        robot: The robot's sample (velocity set).
        obstacles: Obstacle id -> its sample at the robot's stamp, in the pairer's id order;
            ids missing were not paired (``latest`` pairing only).
    """

    robot: PoseSample
    obstacles: dict[str, PoseSample] = field(default_factory=dict)


class MultiPosePairer:
    """Robot samples and ``len(ids)`` obstacle streams -> :class:`MultiFrame`, stamps increasing.

    Args:
        ids: Obstacle ids (distinct).
        pairing: ``latest`` or ``exact`` (see :class:`~.pairing.PosePairer`).
        max_pair_age: ``latest``: largest stamp difference of a pair [s].
        velocity_time_constant: Low-pass of velocities estimated from poses [s].

    Raises:
        ParameterError: No ids, a repeated id, or a bad pairing (from PosePairer).
    """

    def __init__(self, ids: tuple[str, ...] | list[str], pairing: str = 'latest',
                 max_pair_age: float = 0.1, velocity_time_constant: float = 0.1) -> None:
        ids = tuple(ids)
        if not ids or len(set(ids)) != len(ids):
            raise ParameterError('obstacle_ids', f'need distinct ids, got {list(ids)}')
        self.ids = ids
        self.pairing = pairing
        self._pairers = {i: PosePairer(pairing, max_pair_age, velocity_time_constant)
                         for i in ids}
        self._pending: dict[float, tuple[PoseSample, dict[str, PoseSample]]] = {}
        self._last = -float('inf')
        self.dropped = 0  # exact pairing: frames that never completed

    def add_robot(self, sample: PoseSample) -> tuple[list[MultiFrame], list[Rejection]]:
        """A robot sample: the frames it completes (oldest first) and the rejections."""
        frames: list[MultiFrame] = []
        rejections: list[Rejection] = []
        if self.pairing == 'latest':
            paired: dict[str, PoseSample] = {}
            robot = None
            for i in self.ids:
                result = self._pairers[i].add('robot', sample)
                if isinstance(result, Rejection):
                    rejections.append(result)
                elif result is not None:
                    robot, paired[i] = result
            if robot is not None and robot.stamp > self._last:
                self._last = robot.stamp
                frames.append(MultiFrame(robot, paired))
            return frames, rejections
        for i in self.ids:
            self._take(i, self._pairers[i].add('robot', sample), frames, rejections)
        return frames, rejections

    def add_obstacle(self, obstacle_id: str, sample: PoseSample
                     ) -> tuple[list[MultiFrame], list[Rejection]]:
        """A sample of obstacle ``obstacle_id``: the frames it completes and the rejections.

        Raises:
            KeyError: An unknown id.
        """
        frames: list[MultiFrame] = []
        rejections: list[Rejection] = []
        result = self._pairers[obstacle_id].add('obstacle', sample)
        if self.pairing == 'exact':
            self._take(obstacle_id, result, frames, rejections)
        elif isinstance(result, Rejection):
            rejections.append(result)
        return frames, rejections

    def _take(self, obstacle_id: str, result: tuple[PoseSample, PoseSample] | Rejection | None,
              frames: list[MultiFrame], rejections: list[Rejection]) -> None:
        """Exact pairing: file a pair under its stamp; emit the frame once all ids are in."""
        if isinstance(result, Rejection):
            rejections.append(result)
            return
        if result is None:
            return
        robot, obstacle = result
        if robot.stamp <= self._last:
            return
        entry = self._pending.setdefault(robot.stamp, (robot, {}))
        entry[1][obstacle_id] = obstacle
        if len(entry[1]) < len(self.ids):
            return
        for stamp in [s for s in self._pending if s < robot.stamp]:
            del self._pending[stamp]
            self.dropped += 1
        del self._pending[robot.stamp]
        self._last = robot.stamp
        frames.append(MultiFrame(entry[0], {i: entry[1][i] for i in self.ids}))
