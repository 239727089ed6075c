"""The ``sensors`` and ``actuators`` lists: each channel's name and its activity, a period (in
steps, or in seconds or Hz given the spec's ``sample_time``) with an offset, or a 0/1 pattern."""

from __future__ import annotations

from typing import Any

from mrdesign.spec.model import CHANNEL_KEYS, MAX_CHANNEL_PERIOD
from mrdesign.spec.schedule import Channel
from mrdesign.spec.continuous import steps_of
from mrdesign.spec.validate import Problems, describe, finite_number, integer, unknown_keys


def channels(v: Any, path: str, expected: int | None, what: str, problems: Problems,
             sample_time: float | None = None) -> tuple[Channel, ...] | None:
    """The channels of ``sensors`` or ``actuators``, or None (every problem recorded)."""
    if not isinstance(v, list) or not v:
        problems.add(path, f"expected a non-empty list of channels, got {describe(v)}")
        return None
    if expected is not None and len(v) != expected:
        problems.add(path, f"{expected} entries expected ({what}), got {len(v)}")
    prefix = path[0]  # "s" -> y, "a" -> u
    default_stem = "y" if prefix == "s" else "u"
    out: list[Channel] = []
    names: dict[str, int] = {}
    for i, c in enumerate(v):
        cp = f"{path}[{i}]"
        if not isinstance(c, dict):
            problems.add(cp, "expected a mapping with period (and offset) or pattern, "
                             f"got {describe(c)}")
            continue
        unknown_keys(c, CHANNEL_KEYS, cp, problems)
        name = c.get("name", f"{default_stem}{i + 1}")
        if not isinstance(name, str) or not name.strip():
            problems.add(f"{cp}.name", f"expected a non-empty string, got {describe(name)}")
            name = f"{default_stem}{i + 1}"
        elif name in names:
            problems.add(f"{cp}.name", f"duplicate channel name {name!r} "
                                       f"(also {path}[{names[name]}])")
        names.setdefault(name, i)
        timing = [k for k in ("period", "period_s", "rate_hz", "pattern") if k in c]
        if len(timing) > 1:
            both = "both" if len(timing) == 2 else "all of"
            problems.add(cp, f"give one of period, period_s, rate_hz or pattern, not {both} "
                             f"{' and '.join(timing)}")
            continue
        if not timing:
            problems.add(cp, "missing period (a positive integer of steps), period_s, rate_hz "
                             "or pattern (a list of 0/1)")
            continue
        has_pattern = timing[0] == "pattern"
        if has_pattern:
            for key in ("offset", "offset_s"):
                if key in c:
                    problems.add(f"{cp}.{key}", f"{key} goes with a period, not with pattern "
                                                "(shift the pattern instead)")
            pat = c["pattern"]
            if not isinstance(pat, list) or not pat:
                problems.add(f"{cp}.pattern", f"expected a non-empty list of 0/1, got "
                                              f"{describe(pat)}")
                continue
            if len(pat) > MAX_CHANNEL_PERIOD:
                problems.add(f"{cp}.pattern", f"too long: {len(pat)} entries, at most "
                                              f"{MAX_CHANNEL_PERIOD}")
                continue
            bits = []
            for j, b in enumerate(pat):
                if isinstance(b, bool) or b not in (0, 1):
                    problems.add(f"{cp}.pattern[{j}]", f"expected 0 or 1, got {describe(b)}")
                    bits = None
                    break
                bits.append(int(b))
            if bits is None:
                continue
            if not any(bits):
                problems.add(f"{cp}.pattern", "never active: at least one entry must be 1")
                continue
            out.append(Channel(name=name, pattern=tuple(bits)))
            continue
        if timing[0] == "period":
            period = integer(c["period"], f"{cp}.period", problems, minimum=1,
                             what="a positive integer")
        else:
            period = _seconds(c, timing[0], cp, sample_time, problems)
            if period is None:
                continue
        if period is not None and period > MAX_CHANNEL_PERIOD:
            problems.add(f"{cp}.period", f"too large: {period:.3g}, at most "
                                         f"{MAX_CHANNEL_PERIOD}")
            continue
        offset = _offset(c, cp, period, sample_time, problems)
        if offset is None:
            continue
        if period is None:
            continue
        out.append(Channel.periodic(name=name, period=period, offset=offset))
    if len(out) != len(v):
        return None
    return tuple(out)


def _offset(c: dict, cp: str, period: int | None, sample_time: float | None,
            problems: Problems) -> int | None:
    """The channel's ``offset`` (steps) or ``offset_s`` (seconds, in whole steps of
    sample_time), 0 without either; None when wrong (recorded)."""
    if "offset" in c and "offset_s" in c:
        problems.add(cp, "give offset (steps) or offset_s (seconds), not both")
        return None
    if "offset_s" in c:
        value = finite_number(c["offset_s"], f"{cp}.offset_s", problems)
        if value is None:
            return None
        if sample_time is None:
            problems.add(f"{cp}.offset_s", "needs sample_time (seconds per step, at the top "
                                           "level) to be converted to steps")
            return None
        if value == 0:
            return 0
        steps, why = steps_of(abs(value), "s", sample_time)
        if steps is None:
            problems.add(f"{cp}.offset_s", why)
            return None
        off, shown = (steps if value > 0 else -steps), f"{value:g} s ({steps} steps)"
    elif "offset" in c:
        off = integer(c["offset"], f"{cp}.offset", problems, minimum=None, what="an integer")
        if off is None:
            return None
        shown = str(off)
    else:
        return 0
    if period is not None and not 0 <= off < period:
        key = "offset_s" if "offset_s" in c else "offset"
        bound = (f"an integer in [0, {period})" if key == "offset"
                 else f"a value in [0, {period * sample_time:g} s)")
        problems.add(f"{cp}.{key}", f"expected {bound} (the period), got {shown}")
        return None
    return off


def _seconds(c: dict, key: str, cp: str, sample_time: float | None,
             problems: Problems) -> int | None:
    """``period_s`` or ``rate_hz`` in whole steps of sample_time, or None (recorded)."""
    value = finite_number(c[key], f"{cp}.{key}", problems)
    if value is None:
        return None
    if not value > 0:
        problems.add(f"{cp}.{key}", f"expected a positive number, got {describe(c[key])}")
        return None
    if sample_time is None:
        problems.add(f"{cp}.{key}", "needs sample_time (seconds per step, at the top level) "
                                    "to be converted to steps")
        return None
    steps, why = steps_of(value, "s" if key == "period_s" else "Hz", sample_time)
    if steps is None:
        problems.add(f"{cp}.{key}", why)
    elif steps > MAX_CHANNEL_PERIOD:
        problems.add(f"{cp}.{key}", f"too long: {steps} steps, at most {MAX_CHANNEL_PERIOD}")
        return None
    return steps
