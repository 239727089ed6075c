"""S_k, T_k and M against the paper's listing (section VI)."""

import numpy as np

from mrdesign.spec.schedule import Channel, Schedule, activity, schedule_period


def test_paper_schedule_matches_the_paper(paper_spec):
    sch = Schedule.from_channels(paper_spec.sensors, paper_spec.actuators)
    assert sch.M == 12
    # the paper lists T_0..T_11 and S_0..S_11 explicitly
    T = [[1, 1], [0, 0], [1, 0], [0, 1], [1, 0], [0, 0],
         [1, 1], [0, 0], [1, 0], [0, 1], [1, 0], [0, 0]]
    S = [[0, 1], [1, 0], [0, 0], [1, 0], [0, 1], [1, 0],
         [0, 0], [1, 0], [0, 1], [1, 0], [0, 0], [1, 0]]
    np.testing.assert_array_equal(sch.T, T)
    np.testing.assert_array_equal(sch.S, S)
    assert sch.read_at(13) == ["y1"] and sch.updated_at(6) == ["u1", "u2"]


def test_patterns_and_offsets():
    a = Channel.periodic("a", 3, 2)
    b = Channel("b", (1, 1, 0, 0))
    assert a.pattern == (0, 0, 1) and a.describe() == "period 3, offset 2"
    assert schedule_period([a, b]) == 12
    act = activity([a, b], 12)
    assert [k for k in range(12) if act[k, 0]] == [2, 5, 8, 11]
    assert [k for k in range(12) if act[k, 1]] == [0, 1, 4, 5, 8, 9]
    assert all(act[k, 1] == b.active(k) for k in range(30) if k < 12)
