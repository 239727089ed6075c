"""`mrdesign rates`: the candidates read and refused, one base period, every γ* the bound of
the schedule written for it, the Pareto front against an independent sweep."""

from __future__ import annotations

import copy
import dataclasses
import json
import random

import pytest
import yaml
from typer.testing import CliRunner

from mrdesign.api import bound_file, synthesize_with_bound
from mrdesign.cli import app
from mrdesign.errors import SpecError
from mrdesign.rates import front_flags, rate_study
from mrdesign.spec import load_spec, spec_from_dict, spec_from_text

from tests.support import SPECS

ENV = {"COLUMNS": "160", "NO_COLOR": "1"}
LATERAL = yaml.safe_load((SPECS / "lateral.yaml").read_text())
PAPER = yaml.safe_load((SPECS / "paper.yaml").read_text())


def lateral_rates(**rates):
    data = copy.deepcopy(LATERAL)
    data["design"] = {"iterations": 20}
    data.pop("expect", None)
    data["rates"] = rates or {"sensors": {"gyro": [10, 20], "bank": [5, 10]},
                              "actuators": {"aileron": [5, 10]},
                              "cost": {"bank": 2}}
    return spec_from_text(yaml.safe_dump(data))


@pytest.fixture(scope="module")
def study():
    return rate_study(lateral_rates(), jobs=2)


@pytest.mark.parametrize("rates, path, words", [
    ({"sensors": {"camera": [10]}}, "rates.sensors.camera", "no such channel"),
    ({"sensors": {"gyro": []}}, "rates.sensors.gyro", "non-empty list"),
    ({"sensors": {"gyro": [10, -5]}}, "rates.sensors.gyro[1]", "positive number"),
    ({"sensors": {"gyro": [10, 10]}}, "rates.sensors.gyro", "differ"),
    ({"actuators": {"aileron": [5]}, "offsets": "all"}, "rates.offsets", "given or best"),
    ({"actuators": {"aileron": [5]}, "cost": {"aileron": -1}}, "rates.cost.aileron", ">= 0"),
    ({"actuators": {"aileron": [5]}, "price": {}}, "rates.price", "unknown key"),
    ({}, "rates", "no candidates"),
])
def test_a_bad_rates_block_is_refused_naming_the_field(rates, path, words):
    data = copy.deepcopy(LATERAL)
    data["rates"] = rates
    with pytest.raises(SpecError) as exc:
        spec_from_dict(data)
    assert any(p.startswith(path + ":") and words in p for p in exc.value.problems), \
        exc.value.problems


def test_a_discrete_plant_takes_periods_in_whole_steps():
    data = copy.deepcopy(PAPER)
    data["rates"] = {"sensors": {"y1": [1, 2.5]}}
    with pytest.raises(SpecError) as exc:
        spec_from_dict(data)
    assert any("rates.sensors.y1[1]" in p and "whole number" in p for p in exc.value.problems)


def test_one_base_period_for_every_combination():
    s = lateral_rates(sensors={"gyro": [100, 30]})
    st = rate_study(s)
    assert st.base_period == "1/300"              # 100 Hz and 30 Hz: 1/300 s
    periods = sorted(r["periods"]["gyro"] for r in st.rows)
    assert periods == [3, 10]
    assert all(r["periods"]["bank"] == 30 and r["periods"]["aileron"] == 30 for r in st.rows)


def test_every_gamma_star_is_the_bound_of_the_schedule_written_for_it(study, tmp_path):
    assert len(study.rows) == 8 and all(r["status"] == "ok" for r in study.rows)
    for r in random.Random(0).sample(study.rows, 3):
        path = tmp_path / f"r{r['index']}.yaml"
        path.write_text(study.row_spec_text(r))
        spec = spec_from_text(path.read_text())
        assert spec.sample_time == pytest.approx(0.05)
        assert [c.period for c in spec.sensors] == [r["periods"]["gyro"], r["periods"]["bank"]]
        doc, _, _ = bound_file(path)
        assert doc["gamma_bound"] == pytest.approx(r["gamma_star"], rel=1e-4)


def test_the_front_is_what_a_sweep_of_the_costs_gives(study):
    # independent: sorted by cost, a row is on the front when its γ* is below every cheaper
    # or equally cheap row's
    rows = sorted(study.rows, key=lambda r: (r["cost"], r["gamma_star"]))
    best, front = float("inf"), set()
    for r in rows:
        if r["gamma_star"] < best:
            front.add(r["index"])
            best = r["gamma_star"]
    assert {r["index"] for r in study.front} == front
    costs = [r["cost"] for r in study.front]
    assert costs == sorted(costs)


def test_front_flags_on_ties_and_missing_values():
    rows = [{"cost": 1, "gamma_star": 2.0}, {"cost": 1, "gamma_star": 2.0},
            {"cost": 2, "gamma_star": 1.0}, {"cost": 3, "gamma_star": None},
            {"cost": 3, "gamma_star": 1.5}]
    front_flags(rows)
    assert [r["on_front"] for r in rows] == [True, True, True, False, False]


def test_the_cli_writes_the_study_and_designs_the_front(tmp_path):
    data = copy.deepcopy(LATERAL)
    data.pop("expect")
    data["design"] = {"iterations": 30}
    data["rates"] = {"sensors": {"bank": [5, 10]}}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    r = CliRunner().invoke(app, ["rates", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "st"),
                                 "--design", "1", "--write-specs", str(tmp_path / "specs"),
                                 "--json"], env=ENV)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["combinations"] == 2 and doc["base_period"] == "1/20"
    for key in ("rates", "offsets", "base_period", "M", "cost", "gamma_star", "status",
                "on_front"):
        assert all(key in row for row in doc["rows"]), key
    first = min((row for row in doc["rows"] if row["on_front"]), key=lambda row: row["cost"])
    assert first["design"]["verified"]
    # γ* is reached within the bound's own accuracy (1e-4 here), and two starts reach it
    assert first["gamma_star"] * (1 - 1e-4) <= first["design"]["gamma"] <= 1.001 * first["gamma_star"]
    assert (tmp_path / "st.json").exists() and (tmp_path / "st.csv").exists()
    assert len(list((tmp_path / "specs").glob("*.yaml"))) == len(doc["front"])
    # the row's design is synth of the spec written for it (two starts, as the study runs it)
    written = load_spec(tmp_path / "specs" / f"{data['name']}-rates-{first['index']}.yaml")
    written = dataclasses.replace(written, design=dataclasses.replace(written.design, starts=2))
    again, _ = synthesize_with_bound(written)
    assert again.ok and again.gamma == pytest.approx(first["design"]["gamma"], rel=1e-6)
    r = CliRunner().invoke(app, ["rates", str(SPECS / "paper.yaml")], env=ENV)
    assert r.exit_code == 2 and "no rates: block" in r.output


def test_a_discrete_study_is_in_steps_and_best_offsets_do_no_worse_than_given():
    data = copy.deepcopy(PAPER)
    data.pop("expect")
    data["rates"] = {"sensors": {"y2": [2, 4]}, "actuators": {"u2": [3]}}
    given = rate_study(spec_from_text(yaml.safe_dump(data)))
    assert given.base_period == "1 step" and len(given.rows) == 2
    # cost: one per sample, samples per step: y1 every 2, y2 every p, u1 every 2, u2 every 3
    assert sorted(r["cost"] for r in given.rows) == pytest.approx(
        sorted(1 / 2 + 1 / p + 1 / 2 + 1 / 3 for p in (2, 4)))
    data["rates"]["offsets"] = "best"
    best = rate_study(spec_from_text(yaml.safe_dump(data)))
    for g, b in zip(given.rows, best.rows):
        assert b["gamma_star"] <= g["gamma_star"] * (1 + 1e-6)


def test_a_combination_with_too_long_a_period_stops_the_study_naming_its_rates():
    data = copy.deepcopy(LATERAL)
    data.pop("expect")
    data["design"] = {"max_period": 12}
    data["rates"] = {"sensors": {"bank": [10, 3]}}
    with pytest.raises(SpecError) as exc:
        rate_study(spec_from_text(yaml.safe_dump(data)))
    # base 1/60 s: gyro 3 steps, aileron 6; bank 10 Hz is 6 steps (M = 6), 3 Hz 20 (M = 60)
    assert exc.value.problems == ["rates: bank 3: schedule period M = 60 at the base period "
                                  "exceeds design.max_period = 12"]


def test_the_rows_from_a_dask_cluster_are_the_local_rows():
    from distributed import LocalCluster

    s = lateral_rates(sensors={"bank": [5, 10]})
    local = rate_study(s)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        dask = rate_study(s, executor="dask", scheduler=cluster.scheduler_address)
    for a, b in zip(local.rows, dask.rows):
        assert a["rates"] == b["rates"] and a["status"] == b["status"] == "ok"
        assert b["gamma_star"] == pytest.approx(a["gamma_star"], rel=1e-9)
    assert [r["index"] for r in dask.front] == [r["index"] for r in local.front]
