"""The TCP height errors split by slewing: closed forms on made-up errors."""
import numpy as np
import pytest

from tcpest.evaluate.slew_errors import slew_split, slewing_at


def test_each_part_gets_its_own_statistics():
    mask = np.array([False, True, True, False, False, True, False, False])
    e = np.array([0.0, 3.0, -4.0, 1.0, -1.0, 0.0, 2.0, np.nan])  # a NaN is skipped
    s = slew_split({"p": e, "q": 2 * e}, mask)["p"]
    assert s.share == pytest.approx(3 / 8)
    assert s.slewing["rmse"] == pytest.approx(np.sqrt(25 / 3)) and s.slewing["max_abs"] == 4.0
    assert s.still["rmse"] == pytest.approx(np.sqrt(6 / 4)) and s.still["max_abs"] == 2.0
    assert s.slewing["n"] == 3 and s.still["n"] == 4
    assert slew_split({"q": 2 * e}, mask)["q"].slewing["max_abs"] == 8.0
    none = slew_split({"p": e}, np.zeros(8, bool))["p"]
    assert none.share == 0.0 and none.slewing["rmse"] is None and none.still["n"] == 7


def test_the_mask_at_a_reference_s_times_is_the_nearer_log_sample_s():
    t_log = np.arange(10) * 0.1
    mask = np.isin(np.arange(10), [3, 4, 5, 6])  # 0.3 .. 0.6 s
    t = np.array([-0.1, 0.24, 0.26, 0.3, 0.64, 0.66, 0.95, 2.0])
    assert slewing_at(t_log, mask, t).tolist() == [False, False, True, True, True, False, False, False]
