"""Wine-bottle balancing: the holder's balance, the referee and its 3 s of stillness, the oracle on the robot."""

import logging

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from tia_drake.oracle import scenario_for
from tia_drake.scenario import Scenario, replace
from tia_drake.scene_data import WINE
from tia_drake.simulate import run_scenario
from tia_drake.station import MakeParser
from tia_drake.systems.task_monitor import TaskMonitor
from tia_drake.tasks import get_task
from tia_drake.tasks.base import ObjectState
from tia_drake.tasks.wine import SHOULDER_TOP, cradle_centre, hook_holding

logging.getLogger("drake").setLevel(logging.ERROR)
ZERO = np.zeros(3)


def _bottle_in_rack(gap: float, X_TaskRack: RigidTransform, tilt_deg: float = 8.0) -> RigidTransform:
    """The bottle with its shoulder `gap` in front of the board and its neck rising `tilt_deg` through
    the centre of the hole: just clear of the hole's near lower and far upper edges, where it bears."""
    R = RotationMatrix.MakeXRotation(-np.pi / 2 + np.radians(tilt_deg))  # bottle +z along the rack's +y, nose up
    centre = np.array([0.0, 0.0, WINE["hole_height"]])
    shoulder = centre - (WINE["board"][1] / 2 + gap) / np.cos(np.radians(tilt_deg)) * R.col(2)
    return X_TaskRack @ RigidTransform(R, shoulder - SHOULDER_TOP * R.col(2))


def _settle(gap: float, seconds: float = 1.5) -> tuple[float, float]:
    """The holder's tilt (deg) and the bottle's height (m) after it is left in the holder `gap` from the
    board, with no robot."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="lagged"),
                                 builder)
    parser = MakeParser(plant)
    parser.AddModels(url="package://tia_drake/scenes/table.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table"))
    for name in ("wine_bottle", "wine_rack"):
        parser.AddModels(url=f"package://tia_drake/scenes/{name}.sdf")
    plant.Finalize()
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    X_TaskRack = RigidTransform()
    plant.SetFreeBodyPose(context, plant.GetBodyByName("wine_rack"), X_TaskRack)
    plant.SetFreeBodyPose(context, plant.GetBodyByName("wine_bottle"), _bottle_in_rack(gap, X_TaskRack))
    simulator.AdvanceTo(seconds)
    X_WRack = RigidTransform(plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("wine_rack")))  # a copy
    up = X_WRack.rotation().matrix()[2, 2]
    bottle = RigidTransform(plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("wine_bottle"))).translation()
    return float(np.degrees(np.arccos(np.clip(up, -1.0, 1.0)))), float(bottle[2])


def test_the_holder_stands_only_with_the_neck_in_deep_enough():
    # physics, independently of the demonstrator: left in the hole, deep -> stands; shallow -> tips over
    for gap in (0.0, 0.015, 0.025):
        tilt, height = _settle(gap)
        assert tilt < 0.5 and height > 0.07, gap  # upright, the bottle held off the table
    tilt, height = _settle(0.03)  # too shallow: the pair's centre of mass is past the foot
    assert tilt > 5.0 and height < 0.05
    tilt, height = _settle(0.045)  # shallower still: the neck cannot bear on the far edge and slips out
    assert height < 0.05


def _objects(X_B, X_R=RigidTransform([0.0, 0.17, 0.0]), X_H=None, v=ZERO, w=ZERO) -> dict:
    X_H = X_H if X_H is not None else RigidTransform([-0.2, 0.0, 0.3])
    return {"bottle": ObjectState(X_B, v, w), "rack": ObjectState(X_R, ZERO, ZERO),
            "hook": ObjectState(X_H, ZERO, ZERO)}


def test_referee_wants_the_neck_in_the_upright_holder_the_hook_away_and_all_still():
    task = get_task("wine")
    X_R = RigidTransform([0.0, 0.17, 0.0])
    X_B = _bottle_in_rack(0.01, X_R)
    assert task.succeeded(_objects(X_B, X_R)) and task.hold_time == 3.0
    assert task.metrics(_objects(X_B, X_R))["shoulder_gap"] == pytest.approx(0.01, abs=0.002)
    assert not task.succeeded(_objects(X_B, X_R, v=np.array([0.0, 0.0, 0.05])))  # still moving
    assert not task.succeeded(_objects(X_B, X_R, w=np.array([0.3, 0.0, 0.0])))  # still swinging
    tipped = X_R @ RigidTransform(RotationMatrix.MakeXRotation(np.radians(-15.0)))
    assert not task.succeeded(_objects(tipped @ X_R.inverse() @ X_B, tipped))  # holder fallen forward
    on_hook = hook_holding(X_B.rotation().col(2), X_B @ np.array([0.0, 0.0, WINE["com_z"]]))
    np.testing.assert_allclose(cradle_centre(on_hook), X_B @ np.array([0.0, 0.0, WINE["com_z"]]), atol=1e-12)
    assert not task.succeeded(_objects(X_B, X_R, X_H=on_hook))  # not released
    lying = RigidTransform(RotationMatrix.MakeXRotation(-np.pi / 2), [0.1, -0.1, 0.08])
    assert not task.succeeded(_objects(lying, X_R))  # still on its rest


def _scenario(robot: str = "ur5e", seed: int = 0) -> Scenario:
    s = replace(scenario_for("wine", robot), seed=seed, cameras=[])
    s.meshcat.enabled = False
    return s


def test_ur5e_balances_the_bottle_and_a_shallow_insertion_tips_the_holder(monkeypatch):
    ok = run_scenario(_scenario()).summary
    m = ok["task_metrics"]
    assert ok["success"] is True and 8.0 < ok["completion_time_s"] < 16.0
    assert ok["duration_s"] >= ok["completion_time_s"] + 3.0  # judged after 3 s of stillness
    assert m["neck_in_hole"] and m["rack_tilt_deg"] < 1.0 and m["shoulder_gap"] < 0.03
    monkeypatch.setattr(get_task("wine"), "depth_gap", 0.04)  # the neck only part way in
    shallow = _scenario()
    shallow.duration = 14.0
    failed = run_scenario(shallow).summary
    m = failed["task_metrics"]
    assert failed["success"] is False and (m["rack_tilt_deg"] > 5.0 or m["bottle_com_height"] < 0.06)


def test_the_bottle_put_back_on_its_rest_is_lifted_again():
    s = _scenario(seed=2)
    s.duration, s.task_options.perturb_time = 30.0, 5.0  # taken off the hook on the way to the holder
    r = run_scenario(s).summary
    assert r["perturbation"]["time_s"] == pytest.approx(5.0) and "bottle_put_back_on_rest_at" in r["perturbation"]
    assert r["success"] is True and r["completion_time_s"] > 13.0  # a second lift and insertion


def test_same_seed_same_episode():
    runs = []
    for _ in range(2):
        s = _scenario(seed=3)
        s.duration = 4.0
        r = run_scenario(s)
        runs.append(r.station.plant.GetPositionsAndVelocities(r.station.plant.GetMyContextFromRoot(r.context)))
    np.testing.assert_array_equal(runs[0], runs[1])
    task = get_task("wine")
    assert task.sample(3) == task.sample(3) != task.sample(4)


class _WindowTask:
    """A task whose condition holds on [1.0, 1.5) and again from 2.0 on."""

    hold_time = 1.0

    def succeeded(self, objects) -> bool:
        t = objects["clock"].X_TaskObject.translation()[0]
        return 1.0 <= t < 1.5 or t >= 2.0


def test_monitor_wants_the_condition_unbroken_for_the_hold_time():
    class _Body:  # the monitor reads body poses by index
        def index(self):
            return 0

    builder = DiagramBuilder()
    monitor = builder.AddSystem(TaskMonitor(_WindowTask(), {"clock": _Body()}, RigidTransform()))
    velocities = builder.AddSystem(ConstantValueSource(AbstractValue.Make([SpatialVelocity.Zero()])))
    builder.Connect(velocities.get_output_port(), monitor.GetInputPort("body_spatial_velocities"))
    builder.ExportInput(monitor.GetInputPort("body_poses"), "poses")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    status = []
    for t in np.arange(0.0, 3.5, 0.02):
        diagram.get_input_port(0).FixValue(context, AbstractValue.Make([RigidTransform([t + 0.02, 0.0, 0.0])]))
        simulator.AdvanceTo(t + 0.02)
        status.append((t + 0.02, *monitor.get_output_port().Eval(monitor.GetMyContextFromRoot(context))))
    done = [(t, first) for t, ok, first, _, _ in status if ok]
    # [1.0, 1.5) was too short; from 2.0 on it holds, confirmed a second later, dated from its start
    assert done and done[0][0] == pytest.approx(3.0, abs=0.03) and done[0][1] == pytest.approx(2.0, abs=0.03)
