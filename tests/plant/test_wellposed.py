"""Detectability and stabilisability of the periodic design plant (PBH on the lifted pair)."""

import pytest

from mrdesign.errors import SpecError
from mrdesign.plant.periodic import plant_from_spec
from mrdesign.spec import spec_from_dict
from mrdesign.plant.wellposed import check_well_posed, unstable_hidden_modes


def _spec(A, B, C, sensor, actuator):
    return spec_from_dict({"plant": {"A": A, "B": B, "C": C}, "sensors": [sensor],
                           "actuators": [actuator]})


SWAP = [[0, 1.1], [1.1, 0]]   # the states swap every step, growing by 1.1


def test_a_mode_hidden_by_the_schedule_alone():
    """x2 only reaches x1 at odd k: a sensor of x1 read at even k never sees it, one read
    every step does. Undetectability caused by the schedule, not by the plant."""
    every = _spec(SWAP, [[1], [0]], [[1, 0]], {"period": 1}, {"period": 1})
    even = _spec(SWAP, [[1], [0]], [[1, 0]], {"name": "cam", "period": 2}, {"period": 1})
    assert unstable_hidden_modes(plant_from_spec(every)[0]) == ([], [])
    undet, unstab = unstable_hidden_modes(plant_from_spec(even)[0])
    assert len(undet) == 1 and abs(abs(undet[0]) - 1.21) < 1e-9 and not unstab
    with pytest.raises(SpecError, match=r"cam \(period 2, offset 0\)"):
        check_well_posed(even, plant_from_spec(even)[0])


def test_an_actuator_that_cannot_reach_a_mode():
    s = _spec(SWAP, [[1], [0]], [[1, 0]], {"period": 1}, {"name": "valve", "period": 2})
    undet, unstab = unstable_hidden_modes(plant_from_spec(s)[0])
    assert unstab and not undet
    with pytest.raises(SpecError, match="valve"):
        check_well_posed(s, plant_from_spec(s)[0])


def test_paper_specs_are_well_posed(paper_spec):
    for model in ("zero", "hold"):
        import dataclasses
        s = dataclasses.replace(paper_spec, input_model=model)
        check_well_posed(s, plant_from_spec(s)[0])


@pytest.mark.parametrize("scale", [1e8, 1e12, 1e15])
def test_a_large_mode_that_a_sensor_reads_directly_is_seen(scale):
    """The PBH blocks are ranked at comparable norms: a mode growing by 1e8 to 1e15 per step,
    read every second step by a sensor of that state and driven by an actuator updated every
    step, is neither undetectable nor unstabilisable (before, O and R vanished below
    Φ - λI's rounding and the check claimed the mode unseen)."""
    A = [[scale, 0.0], [0.0, 0.5]]
    s = _spec(A, [[1], [1]], [[1, 0]], {"name": "s", "period": 2}, {"period": 1})
    assert unstable_hidden_modes(plant_from_spec(s)[0]) == ([], [])


def test_a_plant_that_overflows_over_one_period_is_one_line_without_warnings():
    """An entry of 1e308: the period's products overflow; one SpecError naming the plant and
    what to do, and no numpy RuntimeWarning on the way."""
    import warnings

    s = _spec([[0, 1], [2, 1e308]], [[0], [1]], [[1, 0]], {"period": 2}, {"period": 1})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SpecError, match="overflow double precision.*rescale") as err:
            check_well_posed(s, plant_from_spec(s)[0])
    assert len(err.value.problems) == 1
