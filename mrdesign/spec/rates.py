"""``rates:`` of a spec: the candidate sampling rates of a rate study (``mrdesign rates``;
``synth`` ignores the block).

    rates:
      sensors:   {gyro: [50, 100, 200], camera: [10, 15, 30]}   # Hz (a continuous plant)
      actuators: {motor: [50, 100]}                              # or periods in steps
      offsets: given                                             # or best
      cost: {gyro: 1, camera: 20, motor: 2}                      # per sample

With a ``sample_time`` the candidates are rates in Hz, else periods in steps (whole numbers).
Channels not listed keep the spec's schedule. ``cost`` is per sample (default 1 for every
channel); a schedule's cost is Σ cost · samples per second (per step without a sample time).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from mrdesign.spec.validate import Problems, describe, mapping, unknown_keys

RATES_KEYS = ("sensors", "actuators", "offsets", "cost")
OFFSET_CHOICES = ("given", "best")


@dataclass(frozen=True)
class Rates:
    """The study's candidates: {channel: (rate in Hz, or period in steps, ...)} for the sensors
    and actuators listed, how offsets are chosen and the cost per sample of each channel."""

    sensors: dict[str, tuple[float, ...]] = field(default_factory=dict)
    actuators: dict[str, tuple[float, ...]] = field(default_factory=dict)
    offsets: str = "given"
    cost: dict[str, float] = field(default_factory=dict)

    @property
    def candidates(self) -> dict[str, tuple[float, ...]]:
        return {**self.sensors, **self.actuators}


def _candidates(block: Any, where: str, names: list[str], in_hz: bool,
                problems: Problems) -> dict[str, tuple[float, ...]]:
    if block is None:
        return {}
    if mapping(block, where, problems) is None:
        return {}
    out = {}
    unit = "rates in Hz" if in_hz else "periods in steps"
    for name, values in block.items():
        path = f"{where}.{name}"
        if name not in names:
            problems.add(path, f"no such channel (the spec's {where.split('.')[1]}: "
                               f"{', '.join(names)})")
            continue
        if not isinstance(values, list) or not values:
            problems.add(path, f"expected a non-empty list of {unit}, got {describe(values)}")
            continue
        good = []
        for i, v in enumerate(values):
            ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
                  and (in_hz or float(v).is_integer()))
            if not ok:
                problems.add(f"{path}[{i}]", f"expected {'a positive number (Hz)' if in_hz else 'a positive whole number of steps'}, got {describe(v)}")
                continue
            good.append(float(v) if in_hz else int(v))
        if len(set(good)) != len(good):
            problems.add(path, "candidates must differ")
        out[name] = tuple(good)
    return out


def rates(value: Any, sensor_names: list[str], actuator_names: list[str], in_hz: bool,
          problems: Problems) -> Rates | None:
    """The ``rates`` block read, or None when absent; every problem is added."""
    if value is None or mapping(value, "rates", problems) is None:
        return None
    unknown_keys(value, RATES_KEYS, "rates", problems)
    sensors = _candidates(value.get("sensors"), "rates.sensors", sensor_names, in_hz, problems)
    actuators = _candidates(value.get("actuators"), "rates.actuators", actuator_names, in_hz,
                            problems)
    if not sensors and not actuators and "sensors" not in value and "actuators" not in value:
        problems.add("rates", "lists no candidates: give rates.sensors and/or rates.actuators")
    offsets = value.get("offsets", "given")
    if offsets not in OFFSET_CHOICES:
        problems.add("rates.offsets", f"expected given or best, got {describe(offsets)}")
        offsets = "given"
    cost: dict[str, float] = {}
    block = value.get("cost", {}) or {}
    if mapping(block, "rates.cost", problems) is not None:
        for name, c in block.items():
            if name not in sensor_names + actuator_names:
                problems.add(f"rates.cost.{name}", "no such channel")
            elif not isinstance(c, (int, float)) or isinstance(c, bool) or c < 0:
                problems.add(f"rates.cost.{name}", f"expected a number >= 0 (cost per sample), "
                                                   f"got {describe(c)}")
            else:
                cost[name] = float(c)
    return Rates(sensors=sensors, actuators=actuators, offsets=offsets, cost=cost)
