import math

import pytest

from auvctl.model import REMUS100, UnknownParameterError, parse_overrides, remus100_parameters


def test_every_parameter_has_unit_source_and_description():
    for name, p in REMUS100.items():
        assert p.unit and p.source and p.description, name
        assert math.isfinite(p.value), name


def test_prestero_appendix_b_values():
    P = remus100_parameters()
    expected = {
        "W": 299,
        "B": 306,
        "m": 30.48,
        "z_G": 0.0196,
        "I_xx": 0.177,
        "I_yy": 3.45,
        "X_uu": -1.62,
        "Z_ww": -131,
        "M_qq": -188,
        "M_uw": 24.0,
        "M_uuds": -6.15,
        "Z_uuds": -9.64,
        "Y_uudr": 9.64,
        "N_uudr": -6.15,
        "K_prop": -0.543,
        "X_prop": 3.86,
        "Z_qdot": -1.93,
        "M_qdot": -4.88,
    }
    for k, v in expected.items():
        assert P[k] == pytest.approx(v), k
    assert P["delta_max"] == pytest.approx(math.radians(13.6))


def test_linearised_table_d2_terms_are_not_in_the_set():
    # the paper's Table 3 mixes these in; using them would count damping twice
    for name in ("X_u", "Z_w", "M_q", "Z_q"):
        assert name not in REMUS100


def test_overrides_by_name_and_errors():
    P = remus100_parameters(B=299)
    assert P["B"] == 299.0 and P.overrides == {"B": 299}
    assert P.with_overrides(W=300)["W"] == 300.0 and P.with_overrides(W=300)["B"] == 299.0
    with pytest.raises(UnknownParameterError, match="did you mean B"):
        remus100_parameters(Bx=1.0)
    with pytest.raises(ValueError, match="finite"):
        remus100_parameters(m=float("nan"))
    with pytest.raises(ValueError, match="positive"):
        remus100_parameters(m=-1)


def test_parse_overrides():
    assert parse_overrides(["B=299", " W = 300.5"]) == {"B": 299.0, "W": 300.5}
    with pytest.raises(ValueError, match="NAME=VALUE"):
        parse_overrides(["B"])
    with pytest.raises(ValueError, match="not a number"):
        parse_overrides(["B=abc"])
