"""Synthetic recognizer crops from plate textures: shaped like rectified crops, texts only
of the kept split, repeatable for a generator state."""

from __future__ import annotations

import numpy as np

from minesim.signs.synth.text_crops import (
    CROP_HEIGHT_PX,
    random_string_text,
    texture_pool,
    train_text_filter,
)
from minesim.signs.synth.world import (
    DEFAULT_SCENARIOS,
    scenario_route,
    scenario_test_families,
    split_of_text,
)


def _clip(rng: np.random.Generator, crop: np.ndarray) -> np.ndarray:
    return np.clip(crop, 0, 255).astype(np.uint8)


def test_crops_are_uint8_rgb_of_the_crop_height_and_carry_kept_texts() -> None:
    pool = texture_pool(np.random.default_rng(0), 12, lambda t: "+" in t, glyphs="AB12",
                        finish=_clip)
    assert len(pool) == 12
    for crop in pool:
        assert crop.image.dtype == np.uint8 and crop.image.shape[0] == CROP_HEIGHT_PX
        assert crop.image.shape[2] == 3 and crop.image.shape[1] > CROP_HEIGHT_PX
        assert "+" in crop.text


def test_the_same_generator_state_gives_the_same_crops() -> None:
    a, b = (texture_pool(np.random.default_rng(7), 4, lambda t: True, "0123", _clip)
            for _ in range(2))
    assert [c.text for c in a] == [c.text for c in b]
    assert all(np.array_equal(x.image, y.image) for x, y in zip(a, b, strict=True))


def test_random_strings_use_only_the_given_glyphs_and_separators() -> None:
    rng = np.random.default_rng(1)
    texts = [random_string_text(rng, "XY9")[1] for _ in range(50)]
    assert set("".join(texts)) <= set("XY9+- ")


def test_the_train_filter_is_the_generator_split() -> None:
    keep = train_text_filter()
    forced = scenario_test_families([scenario_route(p) for p in DEFAULT_SCENARIOS])
    rng = np.random.default_rng(2)
    texts = [random_string_text(rng, "0123456789K+")[1] for _ in range(200)]
    texts += [f"K{k}+{m:03d}" for k in range(3) for m in range(0, 1000, 50)]
    verdicts = [keep(t) for t in texts]
    assert verdicts == [split_of_text(t, forced) == "train" for t in texts]
    assert any(verdicts) and not all(verdicts)
