"""The deployment diagram: smoke runs, base-motion compensation, camera shake, masking."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from tia_drake.scenario import AxisMotion, CameraScenario, Disturbance, Scenario, replace
from tia_drake.simulate import run_scenario
from tia_drake.station import MakeStation


def replace_camera(camera: CameraScenario, **changes) -> CameraScenario:
    import dataclasses

    return dataclasses.replace(camera, **changes)

SHAKE = Disturbance(kind="sinusoid", axes={
    "x": AxisMotion(0.03, 0.5, 0.0), "y": AxisMotion(0.03, 2.0, 45.0), "yaw": AxisMotion(5.0, 1.0, 0.0)})


def scenario(robot: str, **changes) -> Scenario:
    s = Scenario(robot=robot, cameras=[], duration=10.0, metrics_start=2.5)
    s.meshcat.enabled = False
    s.base.disturbance = SHAKE
    return replace(s, **changes)


@pytest.mark.parametrize("robot", ["ur5e", "gen3"])
def test_smoke_run_with_camera(robot):
    s = replace(scenario(robot), duration=0.3, cameras=[CameraScenario()])
    result = run_scenario(s)
    assert result.last_image.shape == (128, 128, 3)
    assert result.summary["real_time_factor"] > 0


def _tracking(robot, compensate):
    s = scenario(robot)
    s.control.compensate_base_motion = compensate
    return run_scenario(s).summary["tracking_error_in_task_frame"]


@pytest.mark.parametrize("robot", ["ur5e", "gen3"])
def test_base_motion_compensation_tracks_the_figure_eight(robot):
    """3 cm / 5 deg base shake at 0.5-2 Hz: <= 5 mm and 2 deg RMS; >= 3x worse uncompensated."""
    on, off = _tracking(robot, True), _tracking(robot, False)
    assert on["position_rms_mm"] <= 5.0
    assert on["rotation_rms_deg"] <= 2.0
    assert off["position_rms_mm"] >= 3.0 * on["position_rms_mm"]


def test_same_seed_same_episode_with_noise():
    s = scenario("ur5e", duration=1.0)
    s.base.disturbance = Disturbance(kind="noise", axes={"x": AxisMotion(0.03), "y": AxisMotion(0.03)})
    def final_state(result):
        plant_context = result.station.plant.GetMyContextFromRoot(result.context)
        log = result.station.tracking_log.FindLog(result.context).data()
        return np.concatenate([result.station.plant.GetPositionsAndVelocities(plant_context), log.ravel()])

    a, b, other = run_scenario(s), run_scenario(s), run_scenario(replace(s, seed=1))
    np.testing.assert_array_equal(final_state(a), final_state(b))
    assert np.max(np.abs(final_state(a) - final_state(other))) > 1e-3


def _render(s: Scenario, t: float):
    station = MakeStation(scenario=s)
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.SetInitialState(context)
    simulator.AdvanceTo(t)
    camera = station.cameras[0]
    rgb = camera.image.GetOutputPort("rgb").Eval(camera.image.GetMyContextFromRoot(context))
    label = camera.image.GetOutputPort("label").Eval(camera.image.GetMyContextFromRoot(context))
    masker_context = camera.masker.GetMyContextFromRoot(context)
    return (station, rgb, label, camera.masker.GetOutputPort("mask").Eval(masker_context),
            camera.masker.GetOutputPort("masked_rgb").Eval(masker_context))


def test_camera_shake_moves_the_rendered_image():
    still = scenario("ur5e", duration=1.0, cameras=[CameraScenario()])
    still.base.disturbance = Disturbance()
    shaken = replace(still)
    shaken.cameras[0].disturbance = Disturbance(kind="sinusoid", axes={
        "x": AxisMotion(0.02, 1.0, 0.0), "yaw": AxisMotion(3.0, 1.0, 0.0)})
    _, rgb_still, *_ = _render(still, 0.25)
    _, rgb_shaken, *_ = _render(shaken, 0.25)  # sin peaks at t = 0.25 s
    _, rgb_still_again, *_ = _render(still, 0.25)
    np.testing.assert_array_equal(rgb_still, rgb_still_again)
    changed = np.any(np.abs(rgb_still.astype(int) - rgb_shaken.astype(int)) > 30, axis=2)
    assert changed.mean() > 0.05


def test_a_stabilised_camera_shows_the_still_view_while_it_turns():
    """The mount turns 2-3 deg about the optical centre; warped back by its measured orientation, the image is
    the still camera's but for the resampling and the shading."""
    still = scenario("ur5e", duration=1.0, cameras=[CameraScenario()])
    still.base.disturbance = Disturbance()
    turning = replace(still)
    turning.cameras[0].disturbance = Disturbance(kind="sinusoid", axes={
        "roll": AxisMotion(2.0, 1.0, 0.0), "pitch": AxisMotion(2.0, 1.0, 60.0), "yaw": AxisMotion(3.0, 1.0, 120.0)})
    stabilised = replace(turning)
    stabilised.cameras[0].stabilise = True
    masked = {}
    for name, s in (("still", still), ("turning", turning), ("stabilised", stabilised)):
        station, rgb, label, mask, masked[name] = _render(s, 0.3)
        if name == "stabilised":
            assert station.cameras[0].stabiliser is not None
            assert rgb.shape[0] > 128 + 20 and rgb.shape[:2] == label.shape  # rendered wider, then warped
        assert masked[name].shape == (128, 128, 3)

    def changed(a, b):  # pixels off by more than 30 grey levels summed over RGB
        return (np.abs(a.astype(int) - b.astype(int)).sum(axis=-1) > 30).mean()

    # measured: 16 % of the pixels turned away, 2.3 % left after the warp (edges resampled between pixels; the
    # renderer's light turns with the camera, ~5 grey levels of shading no warp undoes)
    assert changed(masked["still"], masked["turning"]) > 0.1
    assert changed(masked["still"], masked["stabilised"]) < 0.25 * changed(masked["still"], masked["turning"])
    # a still camera asked to stabilise has nothing to undo: no warp, the same image
    stabilised = replace(still, cameras=[replace_camera(still.cameras[0], stabilise=True)])
    _, _, _, _, still_stabilised = _render(stabilised, 0.3)
    np.testing.assert_array_equal(still_stabilised, masked["still"])


def test_masker_mask_is_exactly_the_robot_in_the_label_image():
    s = scenario("ur5e", duration=1.0, cameras=[CameraScenario(mask_fill=[255, 0, 255])])
    station, rgb, label, mask, masked = _render(s, 0.2)
    plant = station.plant
    # Independently: every body of the robot's model instance, plus the base plate it stands on.
    robot_labels = {int(b) for b in plant.GetBodyIndices(station.robot_instance)} | {int(station.base.end_body.index())}
    expected = np.isin(label, list(robot_labels))
    assert expected.sum() > 100  # the robot is in view
    np.testing.assert_array_equal(mask, expected)
    assert np.all(masked[mask] == [255, 0, 255])
    np.testing.assert_array_equal(masked[~mask], rgb[~mask])
    tool_pixels = label == int(station.tool_body.index())
    assert tool_pixels.sum() > 10 and not np.any(mask[tool_pixels])  # the tool stays visible


def _frame_tracking(frame: str, camera_yaw_deg: float = 0.0, base: Disturbance = Disturbance()):
    camera = CameraScenario(label=False)
    if camera_yaw_deg:
        camera.disturbance = Disturbance(kind="sinusoid", axes={"yaw": AxisMotion(camera_yaw_deg, 1.0, 0.0)})
    s = scenario("ur5e", duration=4.0, metrics_start=1.0, cameras=[camera])
    s.base.disturbance = base
    s.control.action_frame = frame
    return run_scenario(s).summary["tracking_error_in_task_frame"]["position_rms_mm"]


def test_action_frames_under_camera_and_base_shake():
    """The paper's action-frame ablation in the diagram: through the measured task frame the figure-eight is
    tracked under a shaking camera; through the camera's once-calibrated extrinsic the tool is off by the
    camera's turn about its optical centre (predicted here from the geometry alone), and by the base's motion
    when the base shakes; base-frame actions do not see the camera move."""
    yaw_deg = 2.0
    task, camera, base = (_frame_tracking(f, camera_yaw_deg=yaw_deg) for f in ("task", "camera", "base"))
    eye, centre = np.array(CameraScenario().eye), np.array(Scenario().policy.trajectory.center)
    lever = np.linalg.norm((centre - eye)[:2])  # the yaw turns the believed task frame about the eye's vertical
    predicted_mm = 1000 * lever * np.radians(yaw_deg) / np.sqrt(2)  # RMS of a sinusoid
    assert task <= 5.0 and base <= 5.0
    assert 0.6 * predicted_mm <= camera <= 1.4 * predicted_mm, (camera, predicted_mm)
    shaken_base = Disturbance(kind="sinusoid", axes={"x": AxisMotion(0.03, 1.0, 0.0)})
    assert _frame_tracking("camera", base=shaken_base) >= 3.0 * max(task, _frame_tracking("task", base=shaken_base))
