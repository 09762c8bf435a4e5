import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from tia_drake.frames import pose_to_vector9
from tia_drake.policy.scripted import FigureEight, ScriptedTrajectorySource
from tia_drake.policy.source import ActionChunk
from tia_drake.scenario import TrajectoryScenario
from tia_drake.systems.action_chunk_player import ActionChunkPlayer, sample_chunk


class CountingSource:
    """Chunks that move +x at 1 m/s from the observed pose; counts its calls in its state."""

    uses_image = False

    def initial_state(self):
        return 0

    def plan(self, observation, state):
        times = observation.time + 0.1 * np.arange(4)
        p0 = observation.X_TaskTool.translation()
        poses = np.stack([pose_to_vector9(RigidTransform(p0 + [dt, 0, 0])) for dt in 0.1 * np.arange(4)])
        return ActionChunk(times, poses), state + 1


def test_sample_chunk_interpolates_and_holds():
    poses = np.stack([pose_to_vector9(RigidTransform(RotationMatrix.MakeZRotation(a), [a, 0, 0])) for a in (0, 1)])
    chunk = ActionChunk(np.array([1.0, 2.0]), poses)
    X = sample_chunk(chunk, 1.25)
    np.testing.assert_allclose(X.translation(), [0.25, 0, 0])
    assert X.rotation().ToAngleAxis().angle() == pytest.approx(0.25)
    assert sample_chunk(chunk, 0.0).translation()[0] == 0.0
    assert sample_chunk(chunk, 5.0).translation()[0] == 1.0


def test_chunk_validation():
    with pytest.raises(ValueError):
        ActionChunk(np.array([0.0, 0.0]), np.zeros((2, 9)))
    with pytest.raises(ValueError):
        ActionChunk(np.array([0.0]), np.zeros((2, 9)))


def test_replans_at_the_period_and_keeps_the_source_state_in_the_context():
    player = ActionChunkPlayer(CountingSource(), period=0.1)
    assert player.get_output_port().get_name() == "X_TaskTool"
    simulator = Simulator(player)
    context = simulator.get_mutable_context()
    player.GetInputPort("X_TaskTool_measured").FixValue(context, AbstractValue.Make(RigidTransform([0.5, 0, 0])))
    simulator.Initialize()
    simulator.AdvanceTo(0.35)
    chunk, calls, _ = context.get_abstract_state(0).get_value()
    assert calls == 5  # initialisation, then t = 0, 0.1, 0.2, 0.3
    # Last replan at t = 0.3 from x = 0.5: at t = 0.35 the action is 0.5 + 0.05.
    assert player.get_output_port().Eval(context).translation()[0] == pytest.approx(0.55)
    # A fresh context starts the source over.
    assert player.CreateDefaultContext().get_abstract_state(0).get_value()[1] == 0


def test_scripted_source_starts_at_the_observed_pose_and_moves_at_speed():
    traj = TrajectoryScenario(center=[0.0, 0.0, 0.2], size=[0.24, 0.12], speed=0.2, approach_time=2.0)
    source = ScriptedTrajectorySource(traj, chunk_steps=8, chunk_dt=0.1)
    from tia_drake.policy.source import Observation

    X0 = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.1, 0.05, 0.3])
    chunk, start = source.plan(Observation(1.0, X0, None), source.initial_state())
    np.testing.assert_allclose(chunk.poses[0], pose_to_vector9(X0), atol=1e-12)
    t = np.arange(6.0, 12.0, 0.01) + 1.0
    p = source.positions(start, t)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.01
    assert np.median(speed) == pytest.approx(0.2, rel=0.02)
    assert np.ptp(p[:, 0]) == pytest.approx(0.24, rel=0.02)
    # The orientation is held at the first observed one.
    chunk2, _ = source.plan(Observation(5.0, RigidTransform(), None), start)
    np.testing.assert_allclose(chunk2.poses[:, 3:], np.tile(pose_to_vector9(X0)[3:], (9, 1)), atol=1e-12)


def test_figure_eight_closes_and_crosses_the_centre():
    path = FigureEight([0.0, 0.0, 0.2], [0.24, 0.12], speed=0.2, ramp_time=1.0)
    loop = (path.length) / 0.2
    start, later = path.position(np.array([0.0, 0.5 + loop]))
    np.testing.assert_allclose(start, [0, 0, 0.2], atol=1e-9)
    np.testing.assert_allclose(later, [0, 0, 0.2], atol=2e-3)
