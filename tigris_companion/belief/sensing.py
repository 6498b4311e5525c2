"""The mission's camera, detector model and footprint over one belief grid, built in one place.

The planner (`planning/problem.py`), the service (`service/supervisor.py`) and the SITL camera
(`sitl/world.py`) all take them from `Sensing.of(mission, grid)`, so they cannot disagree.
"""

from __future__ import annotations

from typing import NamedTuple

from tigris_companion.belief.camera import Camera
from tigris_companion.belief.coverage import Coverage
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.sensor import SensorModel
from tigris_companion.config import Mission

ARC_CHORD_YAW_RAD = 0.05  # 600 m ahead, a chord's fixed heading misplaces the footprint by 15 m at most


class Sensing(NamedTuple):
    camera: Camera
    sensor: SensorModel
    coverage: Coverage  # the camera's sightings over the grid, within the sensor's cutoff

    @classmethod
    def of(cls, mission: Mission, grid: BeliefGrid) -> Sensing:
        """The mission's camera and sensor; arc chords turning ARC_CHORD_YAW_RAD each at the
        minimum turn radius (the far footprint swings with the heading); footprints cast onto the
        mission's terrain, if it has one."""
        camera = Camera.from_config(mission.camera)
        sensor = SensorModel.from_config(mission.sensor)
        arc_chord_m = ARC_CHORD_YAW_RAD * mission.vehicle.min_turn_radius_m
        return cls(camera, sensor, Coverage(camera, grid.geometry, grid.inside, sensor.cutoff_m, arc_chord_m,
                                            mission.ground))
