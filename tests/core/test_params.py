"""haql_core.params.Param: the one value check of every node, CLI and config (types, ranges, choices)."""

import pytest
from haql_core.params import Param, ParamError


def test_choices_apply_to_numbers_and_strings():
    conn = Param(8, "neighbourhood", choices=(4, 8))
    assert conn.check("connectivity", 4) == 4
    with pytest.raises(ParamError, match=r"connectivity: 5 is not one of 4, 8"):
        conn.check("connectivity", 5)
    with pytest.raises(ParamError, match="expected an integer"):
        conn.check("connectivity", 4.5)
    tie = Param("wall", "ties", choices=("order", "wall"))
    assert tie.check("tie_break", "order") == "order"
    with pytest.raises(ParamError, match="'walls' is not one of order, wall"):
        tie.check("tie_break", "walls")


def test_ranges_and_coercion():
    eta = Param(5.0, "margin", 0.0, 1e6)
    assert eta.check("eta", 1) == 1.0 and isinstance(eta.check("eta", 1), float)
    for bad, why in ((-1.0, "outside"), (float("nan"), "finite"), ("x", "number")):
        with pytest.raises(ParamError, match=why):
            eta.check("eta", bad)
