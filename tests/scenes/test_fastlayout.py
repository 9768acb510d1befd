"""scenes.fastlayout draws exactly scenes.layout's layouts (and leaves the rng alike)."""
import dataclasses

import numpy as np
import pytest

from scenes import fastlayout, layout as layout_lib
from scenes.spec import load_spec


@pytest.mark.parametrize("preset", ["default", "turns", "small", "sparse", "curved"])
def test_same_layouts_and_rng_state_as_the_reference(preset):
    cfg = load_spec(preset).layout
    for seed in range(25):
        ref_rng, fast_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        ref = layout_lib.generate_layout(cfg, ref_rng)
        fast = fastlayout.generate_layout(cfg, fast_rng)
        for field in dataclasses.fields(ref):
            a, b = getattr(ref, field.name), getattr(fast, field.name)
            assert np.array_equal(a, b), (seed, field.name)
        assert ref_rng.random() == fast_rng.random()


def test_crowded_layouts_fall_back_to_the_reference_and_its_error():
    crowded = dataclasses.replace(load_spec("small").layout, litter_count=(9, 9),
                                  obstacle_count=(9, 9), min_separation_m=1.5)
    ref = layout_lib.generate_layout(crowded, np.random.default_rng(1))
    fast = fastlayout.generate_layout(crowded, np.random.default_rng(1))
    assert np.array_equal(ref.litter_xy, fast.litter_xy)
    impossible = dataclasses.replace(crowded, litter_count=(40, 40))
    with pytest.raises(ValueError, match="cannot place"):
        fastlayout.generate_layout(impossible, np.random.default_rng(0))
