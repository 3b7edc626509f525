"""Conditions of ``auvctl compare --condition``: one, or several combined."""

import pytest
from conftest import assert_user_error

from auvctl.evaluation.conditions import CONDITIONS, combine
from auvctl.world.scenarios import get_scenario


def test_one_condition_and_nominal():
    assert combine("nominal") == ("nominal", {})
    name, over = combine("more-obstacles")
    assert name == "more-obstacles" and over == CONDITIONS["more-obstacles"][1]


def test_combined_conditions_have_one_name_and_apply_together():
    a = combine("more-obstacles,strong-current")
    b = combine(" strong-current , more-obstacles,nominal")
    assert a == b and a[0] == "strong-current,more-obstacles"
    sc = get_scenario("low-speed").with_overrides(**a[1])
    assert sc.obstacles.count == (10, 12) and sc.k_max == 12
    assert sc.current.name == "synthetic"
    assert sc.current.kwargs["config"].drift_speed == (0.1, 0.5)


def test_conditions_that_set_the_same_thing_do_not_combine():
    with pytest.raises(ValueError, match="strong-current and cmems-scs both set"):
        combine("cmems-scs,strong-current")
    with pytest.raises(ValueError, match="unknown condition calm"):
        combine("nominal,calm")


def test_compare_refuses_a_bad_combination_in_one_line(tmp_path):
    args = ["compare", "--methods", "apf", "--runs", "1", "--out", str(tmp_path / "o")]
    assert_user_error(
        [*args, "--condition", "strong-current,cmems-scs"],
        tmp_path,
        match="both set the scenario's current",
    )
    assert not (tmp_path / "o").exists()
