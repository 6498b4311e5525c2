"""The mission file's false-positive form: the keys, their defaults and their bounds."""

from __future__ import annotations

import pytest
import yaml

from tigris_companion.belief.sensor import SensorModel
from tigris_companion.config import DEFAULT_MISSION, parse_mission
from tigris_companion.errors import ConfigError


def _mission_text(**sensor) -> str:
    data = yaml.safe_load(DEFAULT_MISSION.read_text())
    for key, value in sensor.items():
        if value is ...:
            data["sensor"].pop(key, None)
        else:
            data["sensor"][key] = value
    return yaml.safe_dump(data, sort_keys=False)


def _problems(text: str) -> str:
    with pytest.raises(ConfigError) as info:
        parse_mission(text, "m.yaml")
    return str(info.value)


def test_the_default_mission_states_the_detector_and_an_older_file_keeps_the_paper():
    """The shipped mission flies the per-frame detector; a file without the keys (as the iros2022
    protocol builds its own) keeps the paper's FPR = 1 - TPR."""
    default = SensorModel.from_config(parse_mission(DEFAULT_MISSION.read_text()).sensor)
    assert default.false_alarms_per_frame == pytest.approx(0.05)
    old = parse_mission(_mission_text(false_positive=..., false_alarms_per_frame=...)).sensor
    assert old.false_positive == "paper" and SensorModel.from_config(old).false_alarms_per_frame is None
    assert SensorModel.from_config(old).fpr(300.0, 50) == pytest.approx(1.0 - SensorModel.from_config(old).tpr(300.0))


@pytest.mark.parametrize("key,value", [("false_alarms_per_frame", -0.1), ("false_alarms_per_frame", 101.0),
                                       ("false_alarms_per_frame", float("inf")), ("false_alarms_per_frame", "a few"),
                                       ("false_positive", "per_cell")])
def test_bad_false_positive_keys_are_named(key, value):
    text = _problems(_mission_text(**{key: value}))
    assert f"sensor.{key}" in text or key in text, text


def test_a_table_sensor_takes_the_same_form():
    text = _mission_text(model="table", a=..., b_per_m=..., c_m=..., range_m=[0.0, 600.0], tpr=[0.95, 0.6],
                         false_positive="per_frame", false_alarms_per_frame=0.2)
    model = SensorModel.from_config(parse_mission(text).sensor)
    assert model.false_alarms_per_frame == pytest.approx(0.2)
    assert model.fpr(100.0, 40) == pytest.approx(0.2 / 40)


def test_the_iros2022_protocol_keeps_the_papers_false_positives():
    from tigris_companion.bench import iros2022

    model = SensorModel.from_config(iros2022.scenario(0).mission().sensor)
    assert model.false_alarms_per_frame is None
    assert model.fpr(200.0, 100) == pytest.approx(1.0 - model.tpr(200.0))
