import numpy as np
import pytest
from pydrake.common.value import AbstractValue

from tia_drake.systems.embodiment_masker import EmbodimentMasker


def test_masks_exactly_the_embodiment_labels_with_the_fill_colour():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, size=(16, 20, 3), dtype=np.uint8)
    label = rng.integers(0, 10, size=(16, 20)).astype(np.int16)
    system = EmbodimentMasker([3, 7], fill_rgb=(255, 0, 128), width=20, height=16)
    context = system.CreateDefaultContext()
    system.GetInputPort("rgb").FixValue(context, AbstractValue.Make(rgb))
    system.GetInputPort("label").FixValue(context, AbstractValue.Make(label))
    mask = system.GetOutputPort("mask").Eval(context)
    np.testing.assert_array_equal(mask, (label == 3) | (label == 7))
    masked = system.GetOutputPort("masked_rgb").Eval(context)
    assert np.all(masked[mask] == [255, 0, 128])
    np.testing.assert_array_equal(masked[~mask], rgb[~mask])


def test_rejects_bad_fill_and_mismatched_sizes():
    with pytest.raises(ValueError, match="fill_rgb"):
        EmbodimentMasker([1], fill_rgb=(1, 2))
    system = EmbodimentMasker([1], width=8, height=8)
    context = system.CreateDefaultContext()
    system.GetInputPort("rgb").FixValue(context, AbstractValue.Make(np.zeros((8, 8, 3), np.uint8)))
    system.GetInputPort("label").FixValue(context, AbstractValue.Make(np.zeros((4, 4), np.int16)))
    with pytest.raises(ValueError, match="differ in size"):
        system.GetOutputPort("masked_rgb").Eval(context)
