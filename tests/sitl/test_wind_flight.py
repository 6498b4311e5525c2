"""Plans in wind flown by the project's SITL in that wind (bench/wind_tracking.py, in-process lock-step).

The waypoint chords lie on the trochoid's ground track, so the SITL's L1 guidance follows the curve, and
the flight takes the flight time the plan was budgeted for. Today's planner (calm air, Dubins) flown in
the same wind overruns it: its edges were costed in ground metres at the airspeed.
"""

from __future__ import annotations

import pytest

from tigris_companion.autopilot.wind import Wind
from tigris_companion.bench.wind_tracking import fly_one


@pytest.mark.slow
def test_a_plan_in_wind_is_flown_close_to_its_path_and_in_its_flight_time(default_mission):
    w = Wind.from_direction(300.0, 10.0, "test")  # 10 m/s at 20 m/s airspeed, across the first legs
    wind = (w.east_m_s, w.north_m_s)
    aware = fly_one(default_mission, wind, wind, iterations=40, budget_m=3000.0)
    calm = fly_one(default_mission, wind, (0.0, 0.0), iterations=40, budget_m=3000.0)
    assert aware["median_m"] < 5.0 and aware["p95_m"] < 20.0, aware
    assert aware["flown_s"] == pytest.approx(aware["planned_s"], rel=0.02)
    assert calm["flown_s"] > 1.05 * calm["planned_s"]
    assert abs(aware["planned_mass"] - aware["flown_mass"]) < 0.03 * aware["flown_mass"]
