"""Multi-rate schedule (docs/method.md §2): channel periods/offsets/patterns → S_k, T_k, M.

A channel is active at k iff its pattern (over its own period) is 1 at ``k mod len(pattern)``;
``period`` with ``offset`` o is the pattern with a single 1 at o. M is the lcm of the channels'
periods; S_k = diag(s_i(k)) and T_k = diag(t_j(k)) are stored as (M, q) and (M, m) 0/1 arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Channel:
    """One sensor or actuator: its name and its 0/1 activity pattern over its own period."""

    name: str
    pattern: tuple[int, ...]
    offset: int | None = None  # set when the channel was given by period + offset

    @classmethod
    def periodic(cls, name: str, period: int, offset: int = 0) -> "Channel":
        return cls(name=name, pattern=tuple(int(i == offset) for i in range(period)),
                   offset=offset)

    @property
    def period(self) -> int:
        return len(self.pattern)

    def active(self, k: int) -> bool:
        return bool(self.pattern[k % self.period])

    def describe(self) -> str:
        if self.offset is not None:
            return f"period {self.period}, offset {self.offset}"
        return "pattern " + "".join(str(b) for b in self.pattern)


def schedule_period(channels: tuple[Channel, ...] | list[Channel]) -> int:
    """M = lcm of the channels' periods (1 for no channels)."""
    return math.lcm(*(c.period for c in channels)) if channels else 1


def activity(channels: tuple[Channel, ...] | list[Channel], M: int) -> np.ndarray:
    """(M, len(channels)) 0/1 float array: entry (k, i) is 1 when channel i is active at k."""
    out = np.zeros((M, len(channels)))
    for i, c in enumerate(channels):
        reps = M // c.period
        out[:, i] = np.tile(np.asarray(c.pattern, dtype=float), reps)
    return out


@dataclass(frozen=True)
class Schedule:
    """S (M, q) for the sensors, T (M, m) for the actuators, and the channel names."""

    S: np.ndarray
    T: np.ndarray
    sensor_names: tuple[str, ...]
    actuator_names: tuple[str, ...]

    @property
    def M(self) -> int:
        return self.S.shape[0]

    @classmethod
    def from_channels(cls, sensors, actuators) -> "Schedule":
        M = schedule_period(tuple(sensors) + tuple(actuators))
        return cls(S=activity(sensors, M), T=activity(actuators, M),
                   sensor_names=tuple(c.name for c in sensors),
                   actuator_names=tuple(c.name for c in actuators))

    def read_at(self, k: int) -> list[str]:
        """Names of the sensors read at time k."""
        return [n for n, s in zip(self.sensor_names, self.S[k % self.M]) if s]

    def updated_at(self, k: int) -> list[str]:
        """Names of the actuators updated at time k."""
        return [n for n, t in zip(self.actuator_names, self.T[k % self.M]) if t]
