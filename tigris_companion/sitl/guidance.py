"""L1 lateral guidance for legs and circles, after ArduPilot's AP_L1_Control (pure).

Follows ``libraries/AP_L1_Control/AP_L1_Control.cpp``: ``update_waypoint`` (straight legs,
with the capture of the leg's start, the head-for-B branch 3 s past it, the cross-track
integrator and ``_prevent_indecision``), ``update_loiter`` (capture, then the PD circle
law; the switch-over where the two demands cross), ``turn_distance`` and ``nav_roll_cd``.
The equivalent-to-true airspeed ratio is 1 (the SITL flies low), so ``loiter_radius`` is the
requested radius and ``turn_distance`` is min(WP_RADIUS, L1 distance).

Vectors are (north_m, east_m) tuples; the 2-D cross product is a x b = a_n b_e - a_e b_n.
A positive lateral acceleration demand turns right (clockwise seen from above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tigris_companion.angles import wrap_pi

G_M_S2 = 9.80665
NU1_LIMIT = 0.7071  # sin of the 45 deg track capture angle
INDECISION_NU_RAD = 0.9 * math.pi


def _cross(a, b) -> float:
    return a[0] * b[1] - a[1] * b[0]


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1]


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


@dataclass(frozen=True)
class L1Params:
    """NAVL1_PERIOD [s], NAVL1_DAMPING and NAVL1_XTRACK_I [1/s] (ArduPlane's defaults: 17, 0.75, 0.02)."""

    period_s: float = 17.0
    damping: float = 0.75
    xtrack_i_gain: float = 0.02


@dataclass(frozen=True)
class LateralDemand:
    """Lateral acceleration demand [m/s^2] (+ right), the cross-track error [m] (+ right of the
    leg, or outside the circle) and, for a circle, whether the circle law flies it (``_WPcircle``)."""

    accel_m_s2: float
    crosstrack_m: float
    on_circle: bool = False


def l1_distance_m(p: L1Params, groundspeed_m_s: float) -> float:
    """The L1 distance: damping * period * V / pi [m]."""
    return p.damping * p.period_s * groundspeed_m_s / math.pi


def turn_distance_m(p: L1Params, groundspeed_m_s: float, wp_radius_m: float, turn_angle_deg: float) -> float:
    """``AP_L1_Control::turn_distance(wp_radius, turn_angle)``: how far before a waypoint the
    next leg starts: min(WP_RADIUS, L1 distance), scaled down linearly for turns under 90 deg."""
    distance_90 = min(wp_radius_m, l1_distance_m(p, max(groundspeed_m_s, 0.1)))
    angle = abs(turn_angle_deg)
    return distance_90 if angle >= 90.0 else distance_90 * angle / 90.0


def nav_roll_rad(accel_m_s2: float, pitch_rad: float) -> float:
    """``AP_L1_Control::nav_roll_cd``: cos(pitch) * atan(a / g), within +-90 deg."""
    return _clamp(math.cos(pitch_rad) * math.atan(accel_m_s2 / G_M_S2), -math.pi / 2, math.pi / 2)


def _toward(vel, unit_from_target) -> float:
    """Nu for flying straight to a point: the angle from the velocity to the point's direction."""
    to = (-unit_from_target[0], -unit_from_target[1])
    return math.atan2(_cross(vel, to), _dot(vel, to))


def _unit(v, fallback):
    n = math.hypot(*v)
    return (v[0] / n, v[1] / n) if n > 1e-6 else fallback


class L1Controller:
    """The L1 controller's state between calls: the cross-track integrator and the last Nu."""

    def __init__(self, params: L1Params = L1Params()):
        self.p = params
        self._xtrack_i = 0.0
        self._last_nu = 0.0

    def reset(self) -> None:
        self._xtrack_i = 0.0

    def _indecision(self, nu: float, target_dir, heading_rad: float) -> float:
        """``_prevent_indecision``: keep the previous turn direction while pointing away."""
        bearing_err = abs(wrap_pi(math.atan2(target_dir[1], target_dir[0]) - heading_rad))
        if (abs(nu) > INDECISION_NU_RAD and abs(self._last_nu) > INDECISION_NU_RAD
                and bearing_err > math.radians(120.0) and nu * self._last_nu < 0.0):
            nu = self._last_nu
        self._last_nu = nu
        return nu

    def update_waypoint(self, pos, vel, heading_rad: float, a, b, dt_s: float) -> LateralDemand:
        """``update_waypoint(prev_WP, next_WP)``: follow the line a -> b [m] at velocity vel [m/s]."""
        p = self.p
        speed = math.hypot(*vel)
        if speed < 0.1:
            speed, vel = 0.1, (0.1 * math.cos(heading_rad), 0.1 * math.sin(heading_rad))
        l1 = l1_distance_m(p, speed)
        ab = (b[0] - a[0], b[1] - a[1])
        ab_len = math.hypot(*ab)
        ab_u = _unit(ab if ab_len >= 1e-6 else (b[0] - pos[0], b[1] - pos[1]),
                     (math.cos(heading_rad), math.sin(heading_rad)))
        a_air = (pos[0] - a[0], pos[1] - a[1])
        crosstrack = _cross(a_air, ab_u)  # ArduPilot's sign: + left of the leg
        a_dist = math.hypot(*a_air)
        along = _dot(a_air, ab_u)
        if a_dist > l1 and along / max(a_dist, 1.0) < -0.7071:
            # behind a +-135 deg arc about A and farther than L1: fly to A
            a_unit = _unit(a_air, ab_u)
            nu = _toward(vel, a_unit)
        elif along > ab_len + speed * 3.0:
            # passed B by 3 s: head for B
            b_unit = _unit((pos[0] - b[0], pos[1] - b[1]), ab_u)
            nu = _toward(vel, b_unit)
        else:
            nu2 = math.atan2(_cross(vel, ab_u), _dot(vel, ab_u))
            nu1 = math.asin(_clamp(crosstrack / max(l1, 0.1), -NU1_LIMIT, NU1_LIMIT))
            if p.xtrack_i_gain <= 0.0:
                self._xtrack_i = 0.0
            elif abs(nu1) < math.radians(5.0):
                self._xtrack_i = _clamp(self._xtrack_i + nu1 * p.xtrack_i_gain * dt_s, -0.1, 0.1)
            nu = nu1 + self._xtrack_i + nu2
        nu = self._indecision(nu, (b[0] - pos[0], b[1] - pos[1]), heading_rad)
        nu = _clamp(nu, -math.pi / 2, math.pi / 2)
        k_l1 = 4.0 * p.damping**2
        return LateralDemand(k_l1 * speed * speed / l1 * math.sin(nu), -crosstrack)

    def update_loiter(self, pos, vel, heading_rad: float, center, radius_m: float, clockwise: bool) -> LateralDemand:
        """``update_loiter(center_WP, radius, loiter_direction)``: capture and fly a circle;
        crosstrack is the radial error (+ outside)."""
        p = self.p
        speed = max(math.hypot(*vel), 1.0)
        l1 = l1_distance_m(p, speed)
        omega = 2.0 * math.pi / p.period_s
        kx, kv = omega * omega, 2.0 * p.damping * omega
        k_l1 = 4.0 * p.damping**2
        direction = 1.0 if clockwise else -1.0
        r_vec = (pos[0] - center[0], pos[1] - center[1])
        dist = math.hypot(*r_vec)
        fallback = _unit(vel, (math.cos(heading_rad), math.sin(heading_rad)))
        r_u = (r_vec[0] / dist, r_vec[1] / dist) if dist > 0.1 else fallback
        xtrack_vel_cap = _cross(r_u, vel)  # tangential speed, + clockwise
        ltrack_vel_cap = -_dot(vel, r_u)  # speed toward the centre
        nu = math.atan2(xtrack_vel_cap, ltrack_vel_cap)
        nu = self._indecision(nu, (-r_u[0], -r_u[1]), heading_rad)
        nu = _clamp(nu, -math.pi / 2, math.pi / 2)
        acc_capture = k_l1 * speed * speed / l1 * math.sin(nu)
        radial_err = dist - radius_m
        pd = radial_err * kx - ltrack_vel_cap * kv
        vel_tangent = xtrack_vel_cap * direction
        if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:  # flying the wrong way round: do not fight it
            pd = max(pd, 0.0)
        centripetal = vel_tangent * vel_tangent / max(0.5 * radius_m, radius_m + radial_err)
        acc_circle = direction * (pd + centripetal)
        if radial_err > 0.0 and direction * acc_capture < direction * acc_circle:
            return LateralDemand(acc_capture, radial_err, on_circle=False)
        return LateralDemand(acc_circle, radial_err, on_circle=True)
