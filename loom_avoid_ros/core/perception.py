"""Measurement model of a monocular camera: what the avoidance law is allowed to see.

:class:`PerceptionModel` turns true robot/obstacle states into (LOS angle, LOS rate, loom)
measurements with optional Gaussian noise, a transport delay, random dropouts, a detection range
and a field of view. It is used by the perception-emulator node and by the simulators, so all
three see the same camera. It works on arrays (one element per encounter) as well as scalars.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .errors import ParameterError
from .fast_perception import scalar_frame
from .geometry import los_geometry

__all__ = ['PerceptionConfig', 'Reason', 'Measurement', 'RandomStream', 'PerceptionModel',
           'VelocityEstimator', 'frame_outcome', 'obstacle_streams', 'MultiPerception']


class Reason(enum.IntEnum):
    """Why a frame did (not) yield a measurement."""

    DETECTED = 0
    INVALID_INPUT = 1   # non-finite values, or robot and obstacle at the same point
    OUT_OF_RANGE = 2
    OUT_OF_FOV = 3
    DROPOUT = 4


@dataclass(frozen=True)
class PerceptionConfig:
    """Camera realism; the default is a perfect, instantaneous, all-seeing sensor.

    Attributes:
        los_noise_std: Std of Gaussian noise on the LOS angle [rad].
        los_rate_noise_std: Std of Gaussian noise on the LOS rate [rad/s].
        loom_noise_std: Std of Gaussian noise on the expansion rate rho_dot/rho [1/s],
            added before the min(., 0) of eq. ``loom`` (a camera measures expansion, which is
            noisy around zero, and reports no loom for a receding object).
        delay: Transport delay [s]: a measurement is released this long after its stamp.
        dropout: Probability that a frame yields nothing.
        max_range: Detection range [m]; farther obstacles are not seen.
        fov: Full horizontal field of view [rad], centred on the robot's heading plus
            ``camera_yaw``; 2 pi sees all around.
        camera_yaw: Camera mounting yaw relative to the robot's heading [rad].
    """

    los_noise_std: float = 0.0
    los_rate_noise_std: float = 0.0
    loom_noise_std: float = 0.0
    delay: float = 0.0
    dropout: float = 0.0
    max_range: float = math.inf
    fov: float = 2.0 * math.pi
    camera_yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ('los_noise_std', 'los_rate_noise_std', 'loom_noise_std', 'delay'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f'must be finite and >= 0, got {value!r}')
        if not (0.0 <= self.dropout < 1.0):
            raise ParameterError('dropout', f'must be a probability in [0, 1), '
                                            f'got {self.dropout!r}')
        if not (self.max_range > 0.0):
            raise ParameterError('max_range', f'must be > 0 (inf allowed), got {self.max_range!r}')
        if not (0.0 < self.fov <= 2.0 * math.pi):
            raise ParameterError('fov', f'must be in (0, 2 pi] rad, got {self.fov!r}')
        if not math.isfinite(self.camera_yaw):
            raise ParameterError('camera_yaw', 'must be finite')

    @property
    def is_ideal(self) -> bool:
        """No noise, delay, dropout, range or FOV limit."""
        return self == PerceptionConfig()


@dataclass(frozen=True)
class Measurement:
    """A frame's measurement: the one measurement type of the package.

    The camera model emits it with arrays (one element per encounter, a validity mask); the
    avoidance session, the simulators and the offline evaluate hand one detected measurement
    around as floats (:meth:`detected`, :meth:`scalar`), and the node builds one from a
    received message, with the frame its LOS angle is expressed in.

    Attributes:
        stamp: Time of the poses it came from [s].
        los: LOS angle lambda [rad], in ``frame_id`` (the world frame unless the node received
            a body-frame bearing).
        los_rate: LOS rate [rad/s].
        loom: Loom [1/s].
        reason: :class:`Reason` per element; only DETECTED elements are measurements.
        frame_id: Frame of ``los``; empty: the world frame of the poses.
        obstacle_id: Which obstacle it measures (a scenario's obstacle name, a tracker's id);
            empty: the single obstacle of a stream without ids. With several obstacles each
            frame yields one measurement per obstacle (:class:`MultiPerception`).
    """

    stamp: float
    los: np.ndarray | float
    los_rate: np.ndarray | float
    loom: np.ndarray | float
    reason: np.ndarray | int = int(Reason.DETECTED)
    frame_id: str = ''
    obstacle_id: str = ''

    @classmethod
    def detected(cls, stamp: float, los: float, los_rate: float, loom: float,
                 frame_id: str = '', obstacle_id: str = '') -> Measurement:
        """One detected measurement of floats (LOS [rad], LOS rate [rad/s], loom [1/s])."""
        return cls(float(stamp), float(los), float(los_rate), float(loom),
                   int(Reason.DETECTED), frame_id, obstacle_id)

    def scalar(self) -> Measurement:
        """This single-element measurement with float values (same stamp, frame and id)."""
        return Measurement(float(self.stamp), float(self.los), float(self.los_rate),
                           float(self.loom), int(np.asarray(self.reason)), self.frame_id,
                           self.obstacle_id)

    @property
    def valid(self) -> np.ndarray:
        """Mask of elements that are measurements."""
        return np.asarray(self.reason) == int(Reason.DETECTED)


class RandomStream(Protocol):
    """What :class:`PerceptionModel` draws its noise and dropouts from (a Generator's subset)."""

    def standard_normal(self, size: tuple[int, ...]) -> np.ndarray:
        """Standard normal draws of shape ``size``."""

    def random(self, size: tuple[int, ...]) -> np.ndarray:
        """Uniform draws in [0, 1) of shape ``size``."""


class PerceptionModel:
    """Stateful camera model: random streams and the delay line.

    Args:
        config: Camera realism.
        seed: Seed of the noise and dropout streams (independent streams, so enabling
            dropouts does not change the noise sequence).
        shape: Shape of one frame (``()`` for one robot, ``(n,)`` for a batch).
        streams: (noise, dropout) random streams replacing the ones ``seed`` makes, e.g. one
            stream per batch element (``core.batch``); each needs ``standard_normal(size)``
            and ``random(size)`` like a ``numpy.random.Generator``. None: from ``seed``.
    """

    def __init__(self, config: PerceptionConfig, seed: int | None = 0,
                 shape: tuple[int, ...] = (), *,
                 streams: tuple[RandomStream, RandomStream] | None = None) -> None:
        self.config = config
        self.shape = shape
        if streams is None:
            noise_seq, drop_seq = np.random.SeedSequence(seed).spawn(2)
            streams = (np.random.default_rng(noise_seq), np.random.default_rng(drop_seq))
        self._noise, self._drop = streams
        self._queue: deque[Measurement] = deque()
        self.last_reason: np.ndarray = np.full(shape, int(Reason.INVALID_INPUT), dtype=np.int8)

    def observe(self, t: float, robot_xy: ArrayLike, robot_vxy: ArrayLike, robot_yaw: ArrayLike,
                obstacle_xy: ArrayLike, obstacle_vxy: ArrayLike) -> list[Measurement]:
        """Process the frame at time ``t`` [s]; return the measurements released now, oldest first.

        With no delay the list holds this frame only. Elements that are not DETECTED carry nan.
        :attr:`last_reason` holds this frame's outcome, released or not.
        """
        if self.shape == ():
            return self._observe_one(t, robot_xy, robot_vxy, robot_yaw, obstacle_xy,
                                     obstacle_vxy)
        return self._observe_arrays(t, robot_xy, robot_vxy, robot_yaw, obstacle_xy,
                                    obstacle_vxy)

    def _observe_one(self, t: float, robot_xy: ArrayLike, robot_vxy: ArrayLike,
                     robot_yaw: ArrayLike, obstacle_xy: ArrayLike, obstacle_vxy: ArrayLike,
                     ) -> list[Measurement]:
        """:meth:`observe` of one frame on floats (:mod:`.fast_perception`), the same values."""
        noise = self._noise.standard_normal((3,))
        drop = self._drop.random(())
        out = scalar_frame(self.config, robot_xy, robot_vxy, robot_yaw, obstacle_xy,
                           obstacle_vxy, tuple(noise.tolist()), float(drop))
        if out is None:  # not a finite single frame: the array path, on the same draws
            return self._observe_arrays(t, robot_xy, robot_vxy, robot_yaw, obstacle_xy,
                                        obstacle_vxy, (noise, drop))
        reason, m_los, m_rate, m_loom = out
        nan = math.nan
        valid = reason == int(Reason.DETECTED)
        code = np.array(reason, dtype=np.int8)
        frame = Measurement(stamp=float(t), los=np.array(m_los if valid else nan),
                            los_rate=np.array(m_rate if valid else nan),
                            loom=np.array(m_loom if valid else nan), reason=code)
        return self._release(t, frame, code)

    def _observe_arrays(self, t: float, robot_xy: ArrayLike, robot_vxy: ArrayLike,
                        robot_yaw: ArrayLike, obstacle_xy: ArrayLike, obstacle_vxy: ArrayLike,
                        draws: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> list[Measurement]:
        """:meth:`observe` on arrays (``draws``: this frame's noise and dropout, if drawn)."""
        cfg = self.config
        geo = los_geometry(robot_xy, robot_vxy, obstacle_xy, obstacle_vxy)
        rho, los, los_rate, rho_dot = (np.asarray(v, dtype=float) for v in
                                       (geo.rho, geo.los, geo.los_rate, geo.rho_dot))
        yaw = np.asarray(robot_yaw, dtype=float)
        # Draws happen every frame, whatever the outcome, so the streams stay aligned between
        # runs that see the obstacle differently.
        noise, drop = draws if draws is not None else (
            self._noise.standard_normal((3,) + self.shape), self._drop.random(self.shape))
        reason, m_los, m_rate, m_loom = frame_outcome(cfg, rho, los, los_rate, rho_dot, yaw,
                                                      noise, drop)
        valid = reason == int(Reason.DETECTED)
        frame = Measurement(
            stamp=float(t), los=np.where(valid, m_los, np.nan),
            los_rate=np.where(valid, m_rate, np.nan), loom=np.where(valid, m_loom, np.nan),
            reason=reason)
        return self._release(t, frame, reason)

    def _release(self, t: float, frame: Measurement, reason: np.ndarray) -> list[Measurement]:
        """Queue ``frame`` in the delay line; return what is released at ``t`` [s]."""
        cfg = self.config
        self._queue.append(frame)
        self.last_reason = reason
        released = []
        while self._queue and self._queue[0].stamp + cfg.delay <= t + 1e-9:
            released.append(self._queue.popleft())
        return released

    @property
    def pending(self) -> int:
        """Frames waiting in the delay line."""
        return len(self._queue)


def obstacle_streams(seed: int | None, index: int) -> tuple[RandomStream, RandomStream]:
    """(noise, dropout) streams of the ``index``-th obstacle of a run seeded ``seed``.

    Index 0 gets exactly the streams of ``PerceptionModel(config, seed)`` (a single-obstacle
    run is unchanged); index k > 0 gets independent streams of its own.
    """
    if index == 0:
        children = np.random.SeedSequence(seed).spawn(2)
    else:
        children = np.random.SeedSequence(seed, spawn_key=(1000 + index,)).spawn(2)
    return np.random.default_rng(children[0]), np.random.default_rng(children[1])


class MultiPerception:
    """One camera model per obstacle: one measurement per obstacle per frame, with its id.

    Each obstacle has its own noise and dropout streams (:func:`obstacle_streams`; the first
    obstacle's are a single-obstacle run's) and its own delay line.

    Args:
        config: Camera realism (shared).
        names: The obstacles' ids (``Measurement.obstacle_id``), in order.
        seed: The run's seed.
        shape: Shape of one frame (as :class:`PerceptionModel`).
    """

    def __init__(self, config: PerceptionConfig, names: tuple[str, ...] | list[str],
                 seed: int | None = 0, shape: tuple[int, ...] = ()) -> None:
        if not names or len(set(names)) != len(names):
            raise ParameterError('names', f'expected unique obstacle ids, got {names!r}')
        self.config = config
        self.names = tuple(names)
        self.models = [PerceptionModel(config, shape=shape, streams=obstacle_streams(seed, k))
                       for k in range(len(self.names))]

    def observe(self, t: float, robot_xy: ArrayLike, robot_vxy: ArrayLike,
                robot_yaw: ArrayLike, obstacles: list[tuple[ArrayLike, ArrayLike]]
                ) -> list[Measurement]:
        """The frame at ``t`` [s] of every obstacle ((position, velocity) in ``names`` order).

        Returns:
            The measurements released now, with their ``obstacle_id``: obstacle by obstacle,
            each obstacle's oldest first.
        """
        if len(obstacles) != len(self.models):
            raise ParameterError('obstacles', f'expected {len(self.models)} obstacles, '
                                              f'got {len(obstacles)}')
        out: list[Measurement] = []
        for name, model, (xy, vxy) in zip(self.names, self.models, obstacles):
            for m in model.observe(t, robot_xy, robot_vxy, robot_yaw, xy, vxy):
                out.append(replace(m, obstacle_id=name))
        return out

    @property
    def last_reason(self) -> list[np.ndarray]:
        """Each obstacle's outcome of the last frame."""
        return [m.last_reason for m in self.models]


class VelocityEstimator:
    """Velocity from successive positions: finite difference through a first-order low-pass.

    v_hat <- v_hat + (1 - exp(-dt/tau)) (dp/dt - v_hat); the first difference initialises
    v_hat. Poses whose stamp does not increase are rejected (returns None).

    Args:
        time_constant: Low-pass time constant tau [s]; 0 gives the raw finite difference.
    """

    def __init__(self, time_constant: float = 0.1) -> None:
        if not (math.isfinite(time_constant) and time_constant >= 0.0):
            raise ParameterError('time_constant', f'must be >= 0, got {time_constant!r}')
        self.time_constant = time_constant
        self._last: tuple[float, np.ndarray] | None = None
        self._velocity: np.ndarray | None = None

    def update(self, t: float, xy: ArrayLike) -> np.ndarray | None:
        """Add a position [m] at time ``t`` [s]; the velocity [m/s] once two poses are known."""
        p = np.asarray(xy, dtype=float)
        if self._last is None:
            self._last = (t, p)
            return None
        t0, p0 = self._last
        dt = t - t0
        if not dt > 0.0:
            return None
        raw = (p - p0) / dt
        self._last = (t, p)
        if self._velocity is None or self.time_constant == 0.0:
            self._velocity = raw
        else:
            gain = 1.0 - math.exp(-dt / self.time_constant)
            self._velocity = self._velocity + gain * (raw - self._velocity)
        return self._velocity

    def reset(self) -> None:
        """Forget the history (e.g. after the tracker jumped)."""
        self._last = None
        self._velocity = None


def frame_outcome(cfg: PerceptionConfig, rho: np.ndarray, los: np.ndarray,
                  los_rate: np.ndarray, rho_dot: np.ndarray, yaw: np.ndarray,
                  noise: np.ndarray, drop: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One frame's outcome and noisy values, elementwise (one frame, or every frame of a bag).

    Args:
        cfg: Camera model.
        rho: True range [m].
        los: True LOS angle [rad].
        los_rate: True LOS rate [rad/s].
        rho_dot: True range rate [m/s].
        yaw: Robot heading [rad].
        noise: Three standard normals per element (LOS, LOS rate, loom), leading axis 3.
        drop: One uniform draw per element (dropout).

    Returns:
        (reason codes as int8, measured LOS [rad], LOS rate [rad/s], loom [1/s]); the values
        are meaningful where the reason is DETECTED.
    """
    reason = np.full(np.broadcast(rho, yaw).shape, int(Reason.DETECTED), dtype=np.int8)
    finite = np.isfinite(rho) & np.isfinite(los_rate) & np.isfinite(rho_dot) & np.isfinite(
        yaw) & (rho > 0.0)
    with np.errstate(invalid='ignore', over='ignore'):
        bearing = np.abs(np.asarray(wrap_angle(los - yaw - cfg.camera_yaw)))
        reason = np.where(drop < cfg.dropout, int(Reason.DROPOUT), reason)
        reason = np.where(bearing > cfg.fov / 2.0, int(Reason.OUT_OF_FOV), reason)
        reason = np.where(rho > cfg.max_range, int(Reason.OUT_OF_RANGE), reason)
        reason = np.where(~finite, int(Reason.INVALID_INPUT), reason)
        m_los = np.asarray(wrap_angle(los + cfg.los_noise_std * noise[0]))
        m_rate = los_rate + cfg.los_rate_noise_std * noise[1]
        expansion = np.divide(rho_dot, rho, out=np.full_like(rho, np.nan), where=rho > 0)
        m_loom = np.minimum(expansion + cfg.loom_noise_std * noise[2], 0.0)
    # finite inputs can still overflow (rho_dot / rho at rho ~ 1e-67): never emit inf
    derived = np.isfinite(m_los) & np.isfinite(m_rate) & np.isfinite(m_loom)
    reason = np.where((reason == int(Reason.DETECTED)) & ~derived, int(Reason.INVALID_INPUT),
                      reason).astype(np.int8)
    return reason, m_los, m_rate, m_loom
