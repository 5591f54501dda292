"""Lockstep input buffer: which simulation instants are complete, oldest first.

In lockstep the sim publishes, for each instant, the robot's odometry and (via the perception
emulator) a frame marker (sensor_msgs/TimeReference: header.stamp = the instant, time_ref = the
stamp of the measurement the frame released, sec = -1 for none) and that measurement. The three
may arrive in any order, and the next instant's messages may arrive before this one's are
complete. :class:`LockstepBuffer` keeps them by stamp and hands out an instant once it has its
odometry and, if the frame released a measurement, once that measurement (accepted or rejected)
has arrived.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from .perception import Measurement
from .session import OdometrySample

__all__ = ['Instant', 'LockstepBuffer']


@dataclass(frozen=True)
class Instant:
    """One complete lockstep instant, or a frame dropped for want of odometry.

    Attributes:
        frame_ns: Stamp of the frame [ns].
        odometry: The instant's odometry; None: the frame is dropped (its odometry was
            rejected, and a later instant's odometry already arrived).
        accel: Acceleration estimated when that odometry arrived [m/s^2].
        measurement: The newest accepted measurement the frame released, or None.
    """

    frame_ns: int
    odometry: OdometrySample | None
    accel: float = 0.0
    measurement: Measurement | None = None


class LockstepBuffer:
    """Odometry, frame markers and measurements buffered by stamp until an instant is complete."""

    def __init__(self) -> None:
        self._odometry: dict[int, tuple[OdometrySample, float]] = {}
        self._frames: deque[tuple[int, int]] = deque()
        self._measurements: deque[tuple[int, Measurement]] = deque()
        self._latest_received_ns = -1

    def add_odometry(self, stamp_ns: int, sample: OdometrySample, accel: float) -> None:
        """An accepted odometry sample of the instant ``stamp_ns`` [ns] and its acceleration."""
        self._odometry[stamp_ns] = (sample, accel)

    def add_frame(self, frame_ns: int, released_ns: int) -> None:
        """A frame marker: instant ``frame_ns`` released the measurement ``released_ns`` [ns].

        A negative ``released_ns`` means the frame released nothing.
        """
        self._frames.append((frame_ns, released_ns))

    def received(self, stamp_ns: int) -> None:
        """A measurement stamped ``stamp_ns`` [ns] arrived, accepted or not."""
        self._latest_received_ns = max(self._latest_received_ns, stamp_ns)

    def add_measurement(self, stamp_ns: int, measurement: Measurement) -> None:
        """An accepted measurement (also counts as :meth:`received`)."""
        self.received(stamp_ns)
        self._measurements.append((stamp_ns, measurement))

    @property
    def waiting(self) -> int:
        """Frame markers not yet handed out."""
        return len(self._frames)

    def ready(self) -> list[Instant]:
        """Every instant complete now, oldest first (dropped frames included, in order)."""
        out: list[Instant] = []
        while self._frames:
            frame_ns, ref_ns = self._frames[0]
            if frame_ns not in self._odometry:
                if any(ns > frame_ns for ns in self._odometry):
                    self._frames.popleft()  # that instant's odometry was rejected
                    out.append(Instant(frame_ns, None))
                    continue
                break
            if ref_ns >= 0 and self._latest_received_ns < ref_ns:
                break  # the measurement this frame released is still in flight
            self._frames.popleft()
            measurement = None
            while self._measurements and ref_ns >= 0 and self._measurements[0][0] <= ref_ns:
                measurement = self._measurements.popleft()[1]
            sample, accel = self._odometry.pop(frame_ns)
            for ns in [ns for ns in self._odometry if ns < frame_ns]:
                del self._odometry[ns]
            out.append(Instant(frame_ns, sample, accel, measurement))
        return out
