
import pytest

from tia_drake import DIAGRAMS_DIR
from tia_drake.config import ConfigError, load_config
from tia_drake.robots import get_robot
from tia_drake.scenario import Scenario, load_scenario, replace


@pytest.mark.parametrize("path", sorted(DIAGRAMS_DIR.glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):
    scenario = load_scenario(path)
    assert scenario.robot in ("ur5e", "gen3")


def test_defaults_validate():
    assert Scenario().validate().robot == "ur5e"


@pytest.mark.parametrize("text, needle", [
    ("robot: ur10", "robot: expected one of ['gen3', 'ur5e'], got 'ur10'"),
    ("tool: sword", "tool: expected one of"),
    ("robt: ur5e", "['robt'] were unknown"),
    ("base: {disturbance: {kind: wobble}}", "base.disturbance.kind"),
    ("base: {disturbance: {axes: {z: {amplitude: 0.01}}}}", "base.disturbance.axes"),
    ("cameras: [{width: 3}]", "cameras[0].width/height"),
    ("plant: {discrete_contact_approximation: tamsi}", "plant.discrete_contact_approximation"),
    ("robot: [ur5e", "invalid Scenario YAML"),
    ("duration: -1", "duration"),
])
def test_bad_values_fail_with_the_field_named(text, needle):
    with pytest.raises(ConfigError) as info:
        load_config(Scenario, text=text)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml: file not found"):
        load_scenario(tmp_path / "nope.yaml")


def test_replace_does_not_mutate_the_original():
    s = Scenario()
    t = replace(s, seed=3)
    t.base.kp[0] = 1.0
    assert s.seed == 0 and s.base.kp[0] != 1.0


def test_unknown_robot_lookup():
    with pytest.raises(ValueError, match="unknown robot 'ur10'"):
        get_robot("ur10")
