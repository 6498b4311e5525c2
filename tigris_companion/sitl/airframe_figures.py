"""Measure the tigris_uav airframe's figures in JSBSim and print them as Markdown tables.

    python -m tigris_companion.sitl.airframe_figures

Every figure is flown, not computed: level trim by airspeed (TECS holding height and speed),
steady turns at a commanded bank (the turn radius from the flown ground track), the climb at
full throttle and the sink at idle at cruise speed (pitch holding the airspeed), and the
stall: idle, height held with pitch until the angle of attack passes the lift-curve peak.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from tigris_companion.geo import Origin
from tigris_companion.sitl.flight_controller import AutopilotParams, FlightController
from tigris_companion.sitl.energy import G_M_S2
from tigris_companion.sitl.flight import Aircraft, StartPose

ORIGIN = Origin(39.64, -74.65, 20.0)
STALL_ALPHA_RAD = 0.23  # peak of the airframe's lift table (sim/jsbsim_aircraft/tigris_uav/tigris_uav.xml)


def _aircraft(airspeed_m_s: float = 20.0) -> Aircraft:
    return Aircraft(ORIGIN, StartPose(0.0, 0.0, 300.0, 0.0), params=AutopilotParams(airspeed_m_s=airspeed_m_s))


def _average(aircraft: Aircraft, seconds: float, controls) -> dict[str, float]:
    rows = []
    for _ in range(int(seconds / aircraft.control_dt_s)):
        c = controls(aircraft)
        aircraft.control_step(c)
        t, n = aircraft.truth, aircraft.nav
        rows.append((t.throttle, t.pitch_rad, t.alpha_rad, c.elevator, t.airspeed_m_s, n.up_m_s, t.roll_rad,
                     t.north_m_s, t.east_m_s, t.propeller_rpm, aircraft.time_s))
    a = np.array(rows)
    course = np.unwrap(np.arctan2(a[:, 8], a[:, 7]))
    turn_rate = (course[-1] - course[0]) / (a[-1, 10] - a[0, 10])
    ground = float(np.mean(np.hypot(a[:, 7], a[:, 8])))
    return {
        "throttle": float(a[:, 0].mean()), "pitch_deg": math.degrees(a[:, 1].mean()),
        "alpha_deg": math.degrees(a[:, 2].mean()), "elevator": float(a[:, 3].mean()),
        "airspeed_m_s": float(a[:, 4].mean()), "climb_m_s": float(a[:, 5].mean()),
        "roll_deg": math.degrees(a[:, 6].mean()), "rpm": float(a[:, 9].mean()),
        "radius_m": ground / abs(turn_rate) if abs(turn_rate) > 1e-6 else math.inf,
    }


def _holding(controller: FlightController, bank_rad: float, height_m: float, airspeed_m_s: float):
    return lambda a: controller.hold(a.nav, bank_rad, height_m, airspeed_m_s)


def trim(airspeed_m_s: float) -> dict[str, float]:
    a = _aircraft(airspeed_m_s)
    hold = _holding(a.controller, 0.0, 300.0, airspeed_m_s)
    _average(a, 40.0, hold)
    return _average(a, 10.0, hold)


def turn(bank_deg: float, airspeed_m_s: float = 20.0) -> dict[str, float]:
    a = _aircraft(airspeed_m_s)
    hold = _holding(a.controller, math.radians(bank_deg), 300.0, airspeed_m_s)
    _average(a, 30.0, hold)
    out = _average(a, 20.0, hold)
    out["ideal_radius_m"] = airspeed_m_s**2 / (G_M_S2 * math.tan(math.radians(bank_deg)))
    return out


def climb(throttle: float, airspeed_m_s: float = 20.0) -> dict[str, float]:
    """Fixed throttle; pitch holds the airspeed (a PI loop on the speed error)."""
    a = _aircraft(airspeed_m_s)
    state = {"integ": 0.0}

    def controls(ac: Aircraft):
        err = ac.nav.airspeed_m_s - airspeed_m_s  # too fast -> pitch up
        state["integ"] = float(np.clip(state["integ"] + 0.02 * err * ac.control_dt_s, -0.3, 0.3))
        pitch = float(np.clip(0.05 * err + state["integ"] + 0.02, -0.4, 0.4))
        return ac.controller.attitude(ac.nav, 0.0, pitch, throttle)

    _average(a, 40.0, controls)
    return _average(a, 15.0, controls)


def stall() -> dict[str, float]:
    """Idle, wings level, the pitch loop holding the height: the airspeed when alpha passes the peak."""
    a = _aircraft(20.0)
    h0 = a.nav.up_m
    while a.time_s < 120.0:
        pitch = min(math.radians(35.0), 0.05 * (h0 - a.nav.up_m) + 0.5 * max(0.0, -a.nav.up_m_s) + math.radians(3.0))
        a.control_step(a.controller.attitude(a.nav, 0.0, pitch, 0.0))
        if a.truth.alpha_rad >= STALL_ALPHA_RAD:
            return {"airspeed_m_s": a.truth.airspeed_m_s, "alpha_deg": math.degrees(a.truth.alpha_rad),
                    "time_s": a.time_s}
    return {"airspeed_m_s": math.nan, "alpha_deg": math.degrees(a.truth.alpha_rad), "time_s": a.time_s}


def main(out=sys.stdout) -> int:
    print("### Level trim (TECS holding height and airspeed; 10 s averages after 40 s)\n", file=out)
    print("| airspeed [m/s] | throttle | pitch [deg] | alpha [deg] | elevator [norm] | prop [rpm] |", file=out)
    print("|---|---|---|---|---|---|", file=out)
    for v in (12.0, 14.0, 16.0, 18.0, 20.0, 22.0, 25.0, 28.0):
        r = trim(v)
        print(f"| {r['airspeed_m_s']:.1f} | {r['throttle']:.3f} | {r['pitch_deg']:.2f} | {r['alpha_deg']:.2f} | "
              f"{r['elevator']:+.3f} | {r['rpm']:.0f} |", file=out)
    print("\n### Steady turns at 20 m/s (radius of the flown ground track)\n", file=out)
    print("| bank [deg] | radius [m] | V^2/(g tan bank) [m] | height rate [m/s] | airspeed [m/s] | throttle |", file=out)
    print("|---|---|---|---|---|---|", file=out)
    for bank in (10.0, 20.0, 22.2, 30.0, 45.0):
        r = turn(bank)
        print(f"| {r['roll_deg']:.1f} | {r['radius_m']:.1f} | {r['ideal_radius_m']:.1f} | {r['climb_m_s']:+.2f} | "
              f"{r['airspeed_m_s']:.1f} | {r['throttle']:.3f} |", file=out)
    print("\n### Climb and sink at 20 m/s, wings level\n", file=out)
    print("| throttle | climb rate [m/s] | pitch [deg] | airspeed [m/s] |", file=out)
    print("|---|---|---|---|", file=out)
    for thr in (1.0, 0.7, 0.0):
        r = climb(thr)
        print(f"| {thr:.1f} | {r['climb_m_s']:+.2f} | {r['pitch_deg']:.2f} | {r['airspeed_m_s']:.1f} |", file=out)
    s = stall()
    print(f"\n### Stall\n\nIdle, wings level, height held with pitch: alpha reaches the lift peak "
          f"({math.degrees(STALL_ALPHA_RAD):.1f} deg) at {s['airspeed_m_s']:.1f} m/s airspeed.", file=out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
