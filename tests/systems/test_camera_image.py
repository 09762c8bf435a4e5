import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.sensors import ImageLabel16I, ImageRgba8U

from tia_drake.systems.camera_image import CameraImage


def make_inputs(system, context, w, h, seed=0):
    rng = np.random.default_rng(seed)
    rgba = ImageRgba8U(w, h)
    rgba.mutable_data[:] = rng.integers(0, 256, size=(h, w, 4), dtype=np.uint8)
    label = ImageLabel16I(w, h)
    label.mutable_data[:] = rng.integers(0, 20, size=(h, w, 1), dtype=np.int16)
    system.GetInputPort("color_image").FixValue(context, AbstractValue.Make(rgba))
    system.GetInputPort("label_image").FixValue(context, AbstractValue.Make(label))
    return rgba.data, label.data


def test_samples_rgb_and_label_at_initialisation_only_until_the_next_period():
    system = CameraImage(32, 24, period=0.1)
    context = system.CreateDefaultContext()
    rgba, label = make_inputs(system, context, 32, 24)
    system.ExecuteInitializationEvents(context)
    rgb = system.GetOutputPort("rgb").Eval(context)
    assert rgb.shape == (24, 32, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb, rgba[:, :, :3])
    np.testing.assert_array_equal(system.GetOutputPort("label").Eval(context), label[:, :, 0])
    # New input without an update: the output still holds the sample (no render on evaluation).
    make_inputs(system, context, 32, 24, seed=1)
    np.testing.assert_array_equal(system.GetOutputPort("rgb").Eval(context), rgba[:, :, :3])


def test_resizes_to_the_configured_size():
    system = CameraImage(64, 48, period=0.1)
    context = system.CreateDefaultContext()
    make_inputs(system, context, 128, 96)
    system.ExecuteInitializationEvents(context)
    assert system.GetOutputPort("rgb").Eval(context).shape == (48, 64, 3)
    label = system.GetOutputPort("label").Eval(context)
    assert label.shape == (48, 64) and label.dtype == np.int16


def test_a_replan_at_the_cameras_period_sees_the_image_of_its_own_instant():
    """A periodic update due with the camera's sample is computed from the state before both: sampled at
    k·period itself, the image would reach the policy one period late (the image of 0.1 s earlier beside
    the proprio of now). The camera samples `lead` before each period instead."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    class Clock(LeafSystem):  # an image whose pixels read the time it was rendered at, in milliseconds
        def __init__(self):
            super().__init__()
            self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(ImageRgba8U(4, 4)), self._calc)

        def _calc(self, context, output):
            image = ImageRgba8U(4, 4)
            ms = int(round(1000 * context.get_time()))
            image.mutable_data[:, :, 0], image.mutable_data[:, :, 1] = ms // 256, ms % 256
            output.set_value(image)

    class Replanner(LeafSystem):  # reads the held image in a periodic update, as the ActionChunkPlayer does
        def __init__(self):
            super().__init__()
            self.image = self.DeclareAbstractInputPort("rgb", AbstractValue.Make(np.zeros((4, 4, 3), np.uint8)))
            self.seen = {}
            self.DeclareAbstractState(AbstractValue.Make(0))
            self.DeclarePeriodicUnrestrictedUpdateEvent(0.1, 0.0, self._update)

        def _update(self, context, state):
            rgb = self.image.Eval(context)
            self.seen[round(context.get_time(), 3)] = int(rgb[0, 0, 0]) * 256 + int(rgb[0, 0, 1])

    for lead, rendered_ms in ((1e-3, lambda k: 100 * k - 1), (0.0, lambda k: 100 * (k - 1))):
        builder = DiagramBuilder()
        clock, camera = builder.AddSystem(Clock()), builder.AddSystem(CameraImage(4, 4, 0.1, sample_label=False,
                                                                                   lead=lead))
        replanner = builder.AddSystem(Replanner())
        builder.Connect(clock.get_output_port(), camera.GetInputPort("color_image"))
        builder.Connect(camera.GetOutputPort("rgb"), replanner.image)
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(0.55)
        assert replanner.seen[0.0] == 0
        assert [replanner.seen[round(0.1 * k, 3)] for k in range(1, 6)] == [rendered_ms(k) for k in range(1, 6)]
    with pytest.raises(ValueError, match="lead 0.1 s"):
        CameraImage(4, 4, 0.1, lead=0.1)
