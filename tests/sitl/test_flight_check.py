"""The flight check's standard square (issue 11): 600 m, four NAV_WAYPOINT corners with a 30 m
acceptance radius at 100 m, LOITER_UNLIM, AUTO; flown with ArduPlane's guidance rules.

What an ArduPlane 4.7 SITL flies on this mission (issue 11): 8-12 m cross-track RMS over the
middle 60 % of each leg. The SITL's figures are in docs/sitl.md.
"""

from __future__ import annotations

import pytest

from tigris_companion.bench.flight_check import TARGETS, check_square, main
from tigris_companion.config import load_mission
from tigris_companion.sitl.runner import autopilot_params


@pytest.mark.parametrize("wind_ne_m_s", [(0.0, 0.0), (0.0, 8.0)], ids=["calm", "wind-8m_s-east"])
def test_square_legs_within_the_targets(wind_ne_m_s):
    mission = load_mission()
    rows = check_square(mission, autopilot_params(mission), wind_ne_m_s)
    assert [r["leg"] for r in rows] == [1, 2, 3, 4]
    for r in rows:
        assert r["reached"], f"corner {r['leg']}"
        assert r["rms_m"] < TARGETS["square_rms_m"], f"leg {r['leg']}"
        assert r["alt_err_m"] < TARGETS["square_alt_err_m"], f"leg {r['leg']}"


def test_bad_param_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--param", "ROLL_LIMIT_DEG=91"])
    assert exit_.value.code == 2
    assert "ROLL_LIMIT_DEG: '91' is outside [0, 90]" in capsys.readouterr().err
