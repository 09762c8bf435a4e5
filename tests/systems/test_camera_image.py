import numpy as np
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
