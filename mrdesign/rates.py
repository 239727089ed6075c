"""The sampling-rate study (``mrdesign rates``): the optimality bound γ* of every combination of
the candidate rates of a spec's ``rates:`` block, the cost of each, and the Pareto front.

γ* is attained by the bound's recovered controller (docs/method.md §10), so it is the best γ
of that schedule for controllers of the design's order: the study compares schedules by what
they can reach, not by where one design happened to stop. Every combination is measured on
one base period, the largest step that divides every candidate and every other channel's
period and offset (a continuous plant is discretised at it, the same matrices for every row;
a discrete plant keeps its step), so that the γ* are of the same noise model and comparable. A combination whose period
cannot detect or stabilise the plant is a row with its reason, not a failure; a study with a
combination whose period M exceeds ``design.max_period`` is refused before any solve, naming
the offending rates. The bounds run in worker processes here or on an existing Dask cluster
(each task is plain data: a row's spec and the settings, no files).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from fractions import Fraction

import yaml

from mrdesign.errors import MrDesignError, SpecError
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.spec import Spec, spec_from_dict
from mrdesign.spec.continuous import common_base_period


@dataclass
class RateStudy:
    """Every combination's row (:func:`rate_study`), the base period and the front."""

    spec: str
    base_period: str                # seconds as a fraction ("1/300"), or "1 step"
    rows: list[dict] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def front(self) -> list[dict]:
        """The rows on the Pareto front (lowest γ* for their cost), cheapest first."""
        return sorted((r for r in self.rows if r["on_front"]), key=lambda r: r["cost"])

    def to_dict(self) -> dict:
        """Plain data: every row without its spec, the front's row indices."""
        return {"spec": self.spec, "base_period": self.base_period,
                "rows": [{k: v for k, v in r.items() if k != "spec"} for r in self.rows],
                "combinations": len(self.rows), "wall_s": self.wall_s,
                "front": [r["index"] for r in self.front]}

    def row_spec_text(self, row: dict) -> str:
        """The YAML of a row's spec (its schedule at the study's base period)."""
        data = {"name": f"{self.spec}-rates-{row['index']}", **{
            k: v for k, v in row["spec"].items() if k != "name"}}
        return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def _seconds(spec: Spec, steps: int) -> Fraction:
    return Fraction(spec.sample_time).limit_denominator(10**6) * steps


def base_period(spec: Spec) -> Fraction | None:
    """The study's base period in seconds (None for a discrete plant: its own step)."""
    if spec.sample_time is None:
        return None
    periods = [1 / Fraction(v).limit_denominator(10**6)
               for vs in spec.rates.candidates.values() for v in vs]
    for c in spec.sensors + spec.actuators:
        if c.name in spec.rates.candidates:
            continue
        if c.offset is None:                     # a pattern: its instants are steps of h
            periods.append(_seconds(spec, 1))
        else:
            periods += [_seconds(spec, c.period)] + ([_seconds(spec, c.offset)] * (c.offset > 0))
    base = common_base_period([float(p) for p in periods])
    return base


def combinations(spec: Spec) -> list[dict[str, float]]:
    """Every combination of the candidates: [{channel: rate (Hz) or period (steps)}]."""
    cand = spec.rates.candidates
    names = list(cand)
    return [dict(zip(names, values)) for values in itertools.product(*(cand[n] for n in names))]


def _channel(c, choice, spec: Spec, base: Fraction | None, offset: int | None) -> dict:
    """A channel of the row's spec, in steps of the base period."""
    scale = 1 if base is None else Fraction(spec.sample_time).limit_denominator(10**6) / base
    if choice is None:                           # not studied: the spec's, stretched to the base
        if c.offset is None:
            pattern = [0] * (c.period * int(scale))
            for i, a in enumerate(c.pattern):
                pattern[i * int(scale)] = a
            return {"name": c.name, "pattern": pattern}
        return {"name": c.name, "period": int(c.period * scale), "offset": int(c.offset * scale)}
    period = int(choice) if base is None else round(1 / (Fraction(choice).limit_denominator(10**6) * base))
    off = 0 if offset is None else offset
    if offset is None and c.offset is not None:  # given: the spec's offset when it still fits
        o = int(c.offset * scale)
        off = o if o < period else 0
    return {"name": c.name, "period": period, "offset": off}


def row_spec(spec: Spec, data: dict, choice: dict, base: Fraction | None,
             offsets: dict | None = None) -> dict:
    """The spec (YAML data) of one combination: its channels in steps of the base period."""
    out = {k: v for k, v in data.items() if k != "rates"}
    if base is not None:
        out["sample_time"] = f"{base.numerator}/{base.denominator}"
    offsets = offsets or {}
    out["sensors"] = [_channel(c, choice.get(c.name), spec, base, offsets.get(c.name))
                      for c in spec.sensors]
    out["actuators"] = [_channel(c, choice.get(c.name), spec, base, offsets.get(c.name))
                        for c in spec.actuators]
    return out


def cost(spec: Spec, row: dict, base: Fraction | None) -> float:
    """Σ cost per sample · samples per second (per step for a discrete plant)."""
    total = 0.0
    for ch in row["sensors"] + row["actuators"]:
        per = len(ch["pattern"]) if "pattern" in ch else ch["period"]
        samples = (sum(ch["pattern"]) if "pattern" in ch else 1) / per
        if base is not None:
            samples /= float(base)
        total += spec.rates.cost.get(ch["name"], 1.0) * samples
    return total


def _bound_of(args) -> dict:
    """γ* of one row's spec (a worker's task): {"gamma_star", "status", "M"}."""
    data, settings = args
    from mrdesign.design.bound import bound_summary
    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.plant.wellposed import check_well_posed

    try:
        s = spec_from_dict(data)
        plant, _, E1k, E2k = plant_from_spec(s)
        check_well_posed(s, plant, settings)
    except MrDesignError as exc:
        return {"gamma_star": None, "status": exc.lines()[0] if exc.lines() else str(exc),
                "M": None}
    doc, _ = bound_summary(plant, E1k, E2k, settings=settings)
    if doc.get("gamma_bound") is None:
        return {"gamma_star": None, "M": plant.M,
                "status": doc.get("reason", "the bound is not reliable")}
    return {"gamma_star": float(doc["gamma_bound"]), "status": "ok", "M": plant.M}


def _periods(row: dict) -> dict[str, int]:
    return {ch["name"]: ch["period"] if "period" in ch else len(ch["pattern"])
            for ch in row["sensors"] + row["actuators"]}


def check_periods(spec: Spec, rows: list[dict], limit: int = 5) -> None:
    """SpecError naming (up to ``limit``) the combinations whose schedule period M, the lcm of
    their channels' periods at the base period, exceeds ``design.max_period``."""
    bad = []
    for r in rows:
        M = math.lcm(*_periods(r["variants"][0]).values())
        if M > spec.design.max_period:
            rates = ", ".join(f"{c} {v:g}" for c, v in r["rates"].items())
            bad.append(f"rates: {rates}: schedule period M = {M} at the base period exceeds "
                       f"design.max_period = {spec.design.max_period}")
    if bad:
        more = [f"... and {len(bad) - limit} more combinations"] if len(bad) > limit else []
        raise SpecError(bad[:limit] + more, spec.path)


def _offset_choices(spec: Spec, row: dict, settings: Settings) -> list[dict]:
    """``offsets: best``: the offsets of the studied channels to try (every combination up
    to ``settings.rates.max_offsets``; beyond, the given ones only)."""
    studied = [ch for ch in row["sensors"] + row["actuators"]
               if ch["name"] in spec.rates.candidates and ch.get("period", 1) > 1]
    ranges = [range(ch["period"]) for ch in studied]
    if not studied or math.prod(len(r) for r in ranges) > settings.rates.max_offsets:
        return [{}]
    return [dict(zip((ch["name"] for ch in studied), o)) for o in itertools.product(*ranges)]


def front_flags(rows: list[dict]) -> None:
    """``on_front``: no other row with a γ* has both a cost and a γ* no larger, one smaller."""
    ok = [r for r in rows if r["gamma_star"] is not None]
    for r in rows:
        r["on_front"] = r["gamma_star"] is not None and not any(
            o is not r and o["cost"] <= r["cost"] and o["gamma_star"] <= r["gamma_star"]
            and (o["cost"] < r["cost"] or o["gamma_star"] < r["gamma_star"]) for o in ok)


def require_rates(spec: Spec) -> None:
    """SpecError when the spec has no ``rates:`` block."""
    if spec.rates is None:
        raise SpecError(["no rates: block (the candidate rates of the study)"], spec.path)


def rate_study(spec: Spec, *, jobs: int = 1, progress: Callable[[int, int], None] | None = None,
               executor: str = "local", scheduler: str | None = None,
               settings: Settings = DEFAULTS) -> RateStudy:
    """γ* of every combination of ``spec.rates`` on one base period, in ``jobs`` processes
    (``executor="local"``) or as tasks on the Dask scheduler at ``scheduler``
    (``executor="dask"``); ``progress(done, total)`` after each. Raises SpecError when the
    spec has no ``rates:``, no common base period exists or a combination's M is too large."""
    from mrdesign.cluster import check_executor

    check_executor(executor, scheduler)
    require_rates(spec)
    t0 = time.perf_counter()
    base = base_period(spec)
    if spec.sample_time is not None and base is None:
        raise SpecError(["rates: the candidates have no common base period (a step of at "
                         "least 1e-6 s dividing every period)"], spec.path)
    if not spec.source_text:
        raise SpecError(["rate_study needs the spec's text (load_spec or spec_from_text): the "
                         "rows' specs are written from it"], spec.path)
    data = yaml.safe_load(spec.source_text)
    tasks, rows = [], []
    for i, choice in enumerate(combinations(spec)):
        first = row_spec(spec, data, choice, base)
        variants = ([first] if spec.rates.offsets == "given" else
                    [row_spec(spec, data, choice, base, o)
                     for o in _offset_choices(spec, first, settings)])
        rows.append({"index": i, "rates": choice, "cost": cost(spec, first, base),
                     "variants": variants})
        tasks += [(i, v) for v in variants]
    check_periods(spec, rows)
    results: dict[int, list] = {}
    total = len(tasks)
    for done, ((i, v), res) in enumerate(zip(tasks, _map_bounds(
            [(v, settings) for _, v in tasks], jobs, executor, scheduler, settings)), start=1):
        results.setdefault(i, []).append((v, res))
        if progress is not None:
            progress(done, total)
    for r in rows:
        del r["variants"]
        tried = results[r["index"]]
        good = [(v, res) for v, res in tried if res["gamma_star"] is not None]
        v, res = min(good, key=lambda vr: vr[1]["gamma_star"]) if good else tried[0]
        r.update(res)
        r["offsets"] = {ch["name"]: ch.get("offset", 0) for ch in v["sensors"] + v["actuators"]
                        if "period" in ch}
        r["periods"] = {ch["name"]: ch.get("period", len(ch.get("pattern", [])))
                        for ch in v["sensors"] + v["actuators"]}
        r["spec"] = v
        r["base_period"] = "1 step" if base is None else f"{base.numerator}/{base.denominator}"
    front_flags(rows)
    study = RateStudy(spec=spec.name, rows=rows,
                      base_period="1 step" if base is None else
                      f"{base.numerator}/{base.denominator}")
    study.wall_s = time.perf_counter() - t0
    return study


def _map_bounds(tasks: list, jobs: int, executor: str, scheduler: str | None,
                settings: Settings) -> Iterable[dict]:
    """``_bound_of`` of every task, in order: here, in ``jobs`` processes, or on Dask."""
    if executor == "dask":
        from mrdesign.cluster import dask_client

        client = dask_client(scheduler, settings)
        try:
            futures = client.map(_bound_of, tasks, pure=False,
                                 key=[f"mrdesign-rates-{k}-{time.time_ns()}"
                                      for k in range(len(tasks))])
            for fut in futures:
                yield fut.result()
        finally:
            client.close()
    elif jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            yield from pool.map(_bound_of, tasks)
    else:
        yield from map(_bound_of, tasks)
