"""One frame into the belief: a hand-worked nadir case, attitude, the SITL camera's geometry, properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tigris_companion.belief.camera import Camera
from tigris_companion.belief.coverage import Coverage
from tigris_companion.belief.grid import BeliefGrid, GridGeometry
from tigris_companion.belief.sensor import SensorModel
from tigris_companion.belief.frame_update import Detection, Pose, apply_frame, place_detections

SENSOR = SensorModel(cutoff_m=600.0, a=1.1, b_per_m=0.01, c_m=610.0)  # the paper's values
NADIR = Camera(math.radians(36.9), math.radians(36.9), 0.0)
FORWARD = Camera(math.radians(36.9), math.radians(36.9), math.radians(65.0))


def grid(cell_m=20.0, n=25, p=0.1, inside=None) -> BeliefGrid:
    geom = GridGeometry((0.0, 0.0), cell_m, (n, n))
    east, north = geom.centres_en_m()
    mask = np.ones(geom.size, dtype=bool) if inside is None else inside(east, north)
    return BeliefGrid(geom, mask, np.where(mask, p, 0.0), east, north)


def coverage(belief: BeliefGrid, camera: Camera) -> Coverage:
    return Coverage(camera, belief.geometry, belief.inside, SENSOR.cutoff_m, arc_chord_m=25.0)


def pose(e=230.0, n=230.0, up=100.0, yaw=0.0, pitch=0.0, roll=0.0) -> Pose:
    return Pose(0.0, e, n, up, yaw, pitch, roll)


def det(u=0.0, v=0.0, score=0.9) -> Detection:
    return Detection(u, v, score, "person")


def test_hand_worked_nadir_frame():
    """Nadir camera 100 m up over cell (11, 11) of a 20 m grid, prior 0.1 everywhere.

    Footprint half-width 100 tan(18.45 deg) = 33.4 m: the 3 x 3 cells around. The detection on
    the optical axis lands in the centre cell at range 100 m: TPR = 1 / (1.1 + e^-5.1) = 0.90408,
    posterior 0.90408*0.1 / (0.90408*0.1 + 0.09592*0.9) = 0.51154. The 4 side cells (range
    101.98 m, TPR 0.90398) and 4 corner cells (103.92 m, TPR 0.90388) get the negative update
    0.09602*0.1 / (0.09602*0.1 + 0.90398*0.9) = 0.011664 and 0.011678.
    """
    b = grid()
    up = apply_frame(b, coverage(b, NADIR), SENSOR, pose(), [det()])
    centre = 11 * 25 + 11
    assert up.positive_cells == (centre,)
    assert up.footprint_cells == 9 and up.cells_updated == 9
    (p,) = up.placed
    assert (p.east_m, p.north_m, p.cell) == (pytest.approx(230.0), pytest.approx(230.0), centre)
    assert p.range_m == pytest.approx(100.0)
    img = b.prob.reshape(25, 25)
    assert img[11, 11] == pytest.approx(0.511543, abs=1e-6)
    for i, j in ((10, 11), (12, 11), (11, 10), (11, 12)):
        assert img[i, j] == pytest.approx(0.011664, abs=1e-6)
    for i, j in ((10, 10), (10, 12), (12, 10), (12, 12)):
        assert img[i, j] == pytest.approx(0.011678, abs=1e-6)
    untouched = np.ones((25, 25), dtype=bool)
    untouched[10:13, 10:13] = False
    assert np.all(img[untouched] == 0.1)
    assert up.entropy_after_bits == pytest.approx(b.entropy_bits())
    assert up.entropy_before_bits == pytest.approx(625 * (-(0.1 * math.log2(0.1) + 0.9 * math.log2(0.9))))


def test_empty_frame_is_negative_evidence():
    b = grid()
    up = apply_frame(b, coverage(b, NADIR), SENSOR, pose(), [])
    assert up.positive_cells == () and up.cells_updated == 9
    assert up.entropy_drop_bits > 0
    assert np.all(b.prob.reshape(25, 25)[10:13, 10:13] < 0.012)


def test_roll_moves_the_ray():
    """Flying east (ENU yaw 0) with 30 deg right wing down, the belly camera looks left: north of nadir."""
    b = grid(cell_m=10.0, n=60)
    placed, _ = place_detections(coverage(b, NADIR), b, 600.0, pose(e=300, n=300, roll=math.radians(30)), [det()])
    assert placed[0].east_m == pytest.approx(300.0)
    assert placed[0].north_m == pytest.approx(300.0 + 100.0 * math.tan(math.radians(30)))
    assert placed[0].range_m == pytest.approx(100.0 / math.cos(math.radians(30)))


def test_image_edges_follow_the_documented_convention():
    """u = +1 is the right edge (south when flying east), v = +1 the bottom edge (nearer the nadir)."""
    b = grid(cell_m=10.0, n=100)
    c = coverage(b, FORWARD)
    pts, _ = place_detections(c, b, 600.0, pose(e=100, n=500, up=120), [det(0, 0), det(1, 0), det(0, 1), det(0, -0.3)])
    centre, right, bottom, top = pts
    assert right.north_m < centre.north_m
    assert bottom.east_m < centre.east_m < top.east_m  # forward is east
    assert centre.east_m == pytest.approx(100 + 120 * math.tan(math.radians(65)))


def test_the_sitl_camera_and_the_service_agree_on_geometry(default_mission):
    """A ground point projected by the SITL's camera to (u, v) is cast back onto itself."""
    from tigris_companion.sitl.world import CameraPose, CameraSim, draw_targets  # tests may use the SITL

    b = grid(cell_m=10.0, n=100)
    mission_grid = BeliefGrid.from_mission(default_mission)
    sim = CameraSim(default_mission, mission_grid, draw_targets(mission_grid, np.random.default_rng(0), count=0))
    assert sim.camera == FORWARD
    heading = math.radians(70.0)
    cam_pose = CameraPose(200.0, 300.0, 130.0, math.radians(12.0), math.radians(4.0), heading)
    target_e, target_n = np.array([480.0, 430.0]), np.array([420.0, 350.0])
    u, v, _, ok = sim.project(cam_pose, target_e, target_n)
    assert ok.all()
    p = pose(e=200.0, n=300.0, up=130.0, yaw=math.pi / 2 - heading, pitch=math.radians(4.0), roll=math.radians(12.0))
    placed, unplaced = place_detections(coverage(b, FORWARD), b, 600.0, p, [det(u[0], v[0]), det(u[1], v[1])])
    assert not unplaced
    assert [round(q.east_m, 6) for q in placed] == [480.0, 430.0]
    assert [round(q.north_m, 6) for q in placed] == [420.0, 350.0]


def test_detections_that_cannot_be_placed():
    b = grid(cell_m=10.0, n=100, inside=lambda e, n: e < 600)
    c = coverage(b, FORWARD)
    p = pose(e=100, n=500, up=120)
    _, unplaced = place_detections(c, b, 600.0, p, [det(score=0.2)], min_score=0.5)
    assert unplaced[0].reason == "low score"
    # Nose 40 deg up: the image's top edge, 83 deg from nadir in level flight, looks above the horizon.
    _, unplaced = place_detections(c, b, 600.0, pose(e=100, n=500, up=120, pitch=math.radians(40)), [det(0, -1)])
    assert unplaced[0].reason == "above the horizon"
    _, unplaced = place_detections(c, b, 600.0, pose(e=100, n=500, up=400), [det(0, -1)])
    assert unplaced[0].reason == "beyond the sensor cutoff"
    _, unplaced = place_detections(c, b, 600.0, pose(e=500, n=500, up=120), [det(0, 0)])  # lands at e = 757
    assert unplaced[0].reason == "outside the search area"


def test_a_frame_on_the_ground_changes_nothing():
    b = grid()
    up = apply_frame(b, coverage(b, NADIR), SENSOR, pose(up=0.0), [det()])
    assert up.outside_area and up.unplaced[0].reason == "camera not above the ground"
    assert np.all(b.prob == 0.1)


def test_low_score_detection_counts_as_no_detection():
    b = grid()
    up = apply_frame(b, coverage(b, NADIR), SENSOR, pose(), [det(score=0.3)], min_score=0.5)
    assert up.positive_cells == () and b.prob[11 * 25 + 11] < 0.1


def test_a_footprint_outside_the_area():
    b = grid(inside=lambda e, n: e < 100)
    up = apply_frame(b, coverage(b, NADIR), SENSOR, pose(e=400, n=400), [det()])
    assert up.outside_area and up.footprint_cells == 0 and up.placed == ()
    assert up.entropy_drop_bits == 0


def test_many_detections_in_one_cell_are_one_measurement():
    b1, b2 = grid(), grid()
    apply_frame(b1, coverage(b1, NADIR), SENSOR, pose(), [det(0.0, 0.0)])
    up = apply_frame(b2, coverage(b2, NADIR), SENSOR, pose(), [det(0.0, 0.0), det(0.05, 0.05), det(-0.05, 0.0)])
    assert len(up.placed) == 3 and len(up.positive_cells) == 1
    assert np.array_equal(b1.prob, b2.prob)


# --- properties ---------------------------------------------------------------------------

angles = st.floats(-0.6, 0.6)
uv = st.floats(-1.0, 1.0)


@settings(max_examples=60, deadline=None)
@given(
    prior=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=8),
    e=st.floats(-200, 1200), n=st.floats(-200, 1200), up=st.floats(30, 500),
    yaw=st.floats(-math.pi, math.pi), pitch=angles, roll=angles,
    dets=st.lists(st.tuples(uv, uv), max_size=6),
    forward=st.booleans(),
)
def test_probabilities_stay_in_the_unit_interval_and_move_the_right_way(prior, e, n, up, yaw, pitch, roll, dets, forward):
    b = grid(cell_m=25.0, n=40)
    b.prob[:] = np.resize(np.asarray(prior), b.prob.size)  # includes exact 0 and 1
    old = b.prob.copy()
    p = pose(e, n, up, yaw, pitch, roll)
    up_ = apply_frame(b, coverage(b, FORWARD if forward else NADIR), SENSOR, p, [det(u, v) for u, v in dets])
    assert np.all((b.prob >= 0) & (b.prob <= 1)) and np.all(np.isfinite(b.prob))
    assert math.isfinite(up_.entropy_after_bits)
    changed = np.flatnonzero(b.prob != old)
    seen = coverage(b, FORWARD if forward else NADIR).frame(p.frame_pose, pitch_rad=pitch, roll_rad=roll)
    assert set(changed) <= set(seen.cells) | set(up_.positive_cells)
    # A positive measurement raises the belief where TPR > 0.5; a negative one lowers it.
    ranges = np.sqrt((b.centres_east_m - e) ** 2 + (b.centres_north_m - n) ** 2 + up**2)
    tpr = SENSOR.tpr(ranges)
    clipped_old = np.clip(old, 1e-9, 1 - 1e-9)
    for c in up_.positive_cells:
        assert (b.prob[c] - clipped_old[c]) * (tpr[c] - 0.5) >= -1e-12
    for c in set(seen.cells) - set(up_.positive_cells):
        assert (b.prob[c] - clipped_old[c]) * (tpr[c] - 0.5) <= 1e-12


def test_hand_worked_nadir_frame_with_the_per_frame_detector():
    """The hand-worked frame above with `false_positive: per_frame`, 0.05 false alarms per frame:
    the 9 footprint cells share FPR q = 0.05 / 9. The centre cell's detection: 0.90408*0.1 /
    (0.90408*0.1 + q*0.9) = 0.94759 (a detector's hit is strong evidence, unlike the paper's
    0.51154); a side cell's miss: 0.09602*0.1 / (0.09602*0.1 + (1-q)*0.9) = 0.010615."""
    detector = SensorModel(cutoff_m=600.0, false_alarms_per_frame=0.05, a=1.1, b_per_m=0.01, c_m=610.0)
    b = grid()
    apply_frame(b, coverage(b, NADIR), detector, pose(), [det()])
    q = 0.05 / 9
    f_centre, f_side = detector.tpr(100.0), detector.tpr(math.hypot(100.0, 20.0))
    assert b.prob[11 * 25 + 11] == pytest.approx(f_centre * 0.1 / (f_centre * 0.1 + q * 0.9), rel=1e-9)
    assert b.prob[11 * 25 + 11] == pytest.approx(0.94759, abs=1e-5)
    side = (1 - f_side) * 0.1 / ((1 - f_side) * 0.1 + (1 - q) * 0.9)
    assert b.prob[11 * 25 + 12] == pytest.approx(side, rel=1e-9) and side == pytest.approx(0.010615, abs=1e-6)
    assert detector.fpr(700.0, 9) == pytest.approx(detector.tpr(700.0)), "beyond the cutoff a frame says nothing"


@settings(max_examples=40, deadline=None)
@given(prior=st.floats(0.0, 1.0), e=st.floats(0, 500), n=st.floats(0, 500), up=st.floats(30, 300),
       rate=st.floats(0.0, 5.0), dets=st.lists(st.tuples(uv, uv), max_size=4))
def test_the_per_frame_detector_moves_beliefs_the_right_way(prior, e, n, up, rate, dets):
    """With per-frame false alarms TPR > FPR in view: a hit raises the belief, a miss lowers it."""
    detector = SensorModel(cutoff_m=600.0, false_alarms_per_frame=rate, a=1.1, b_per_m=0.01, c_m=610.0)
    b = grid(cell_m=25.0, n=20, p=prior)
    old = np.clip(b.prob.copy(), 1e-9, 1 - 1e-9)
    up_ = apply_frame(b, coverage(b, NADIR), detector, pose(e, n, up), [det(u, v) for u, v in dets])
    assert np.all((b.prob >= 0) & (b.prob <= 1)) and np.all(np.isfinite(b.prob))
    for c in up_.positive_cells:
        assert b.prob[c] >= old[c] - 1e-12
    seen = coverage(b, NADIR).frame(pose(e, n, up).frame_pose, pitch_rad=0.0, roll_rad=0.0)
    for c in set(seen.cells) - set(up_.positive_cells):
        assert b.prob[c] <= old[c] + 1e-12


def test_planner_and_sitl_camera_take_one_sensing(default_mission):
    """Camera, sensor and coverage come from `Sensing.of` for the planner, the service and the
    SITL camera: the same camera and sensor, and arc chords of ARC_CHORD_YAW_RAD at the minimum
    turn radius (the service once built its own with a bare 10 m chord)."""
    from tigris_companion.belief.sensing import ARC_CHORD_YAW_RAD, Sensing
    from tigris_companion.planning.problem import Problem
    from tigris_companion.sitl.world import CameraSim, draw_targets  # tests may use the SITL

    problem = Problem.from_mission(default_mission)
    sim = CameraSim(default_mission, problem.belief, draw_targets(problem.belief, np.random.default_rng(0), count=0))
    camera, sensor, cov = Sensing.of(default_mission, problem.belief)
    assert sim.camera == problem.camera == camera and sim.sensor == problem.sensor == sensor
    assert cov.arc_chord_m == problem.coverage.arc_chord_m == pytest.approx(
        ARC_CHORD_YAW_RAD * default_mission.vehicle.min_turn_radius_m)
