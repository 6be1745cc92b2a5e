"""Synthetic recognizer training crops: plate textures cut and degraded like rectified crops.

A texture crop is the plate face :func:`~minesim.signs.texture.render_sign_texture` draws
for a text, cut the way the reader's rectification cuts plates (0-14 % inset, corners
jittered), brought down to the resolution of a plate 12-60 px tall in the camera image
and up again, dirtied, unevenly lit, dusty, noisy; a ``finish`` the caller gives applies
the last, camera-side degradations (the recognizer trainer's photometric augmentation).
Texts are in the style of the generator's sign texts (:func:`random_sign_text`) or
random strings of the recognizer's glyphs in a sign-like shape (:func:`random_string_text`:
without these a recognizer learns the training texts' spelling instead of the glyphs).
:func:`train_text_filter` keeps only texts of the generator's *train* split
(:mod:`minesim.signs.synth.world`), so no held-out text family is ever rendered.

Deterministic: the same generator state gives the same crops. No torch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from minesim.signs.model import Sign
from minesim.signs.texture import plate_width_for_text, render_sign_texture

UInt8Image = np.ndarray  # (H, W, 3) uint8 RGB
# The caller's last degradation: (rng, float32 RGB crop) -> uint8 RGB crop.
Finish = Callable[[np.random.Generator, np.ndarray], UInt8Image]

_LOCATION_LETTERS = "SNEWBCDMT"
_EQUIPMENT = ("PUMP P-{:02d}", "FAN F-{:d}", "BELT B{:02d}", "VALVE V-{:02d}", "TR-{:03d}",
              "SUBSTN {:d}", "CONV C-{:d}", "DOOR D-{:02d}", "XC-{:02d}")
_NAMED = {"refuge": "REFUGE R{:d}", "escape": "ESCAPE EXIT {:d}",
          "junction": "JUNCTION J{:d}"}
PLATE_HEIGHT_M = 0.3
TEXTURE_PX_PER_M = 200.0  # texture resolution (a 60 px tall face)
CROP_HEIGHT_PX = 48  # height of the crops made (the rectifier's output height)


@dataclass(frozen=True, eq=False)
class TextCrop:
    """A synthetic crop and the text it carries."""

    image: UInt8Image
    text: str


def random_sign_text(rng: np.random.Generator) -> tuple[str, str]:
    """A (kind, text) in the style of minesim's sign texts (any split: filter after)."""
    kind = str(rng.choice(["mileage", "mileage", "location", "equipment", "equipment",
                           "refuge", "escape", "junction"]))
    if kind == "mileage":
        return kind, f"K{int(rng.integers(0, 100))}+{int(rng.integers(0, 100)) * 10:03d}"
    if kind == "location":
        letter = _LOCATION_LETTERS[int(rng.integers(len(_LOCATION_LETTERS)))]
        return kind, f"{letter}{int(rng.integers(1, 10))}-{int(rng.integers(1, 40)):02d}"
    if kind == "equipment":
        template = _EQUIPMENT[int(rng.integers(len(_EQUIPMENT)))]
        upper = 999 if "{:03d}" in template else (99 if "{:02d}" in template else 9)
        return kind, template.format(int(rng.integers(1, upper + 1)))
    return kind, _NAMED[kind].format(int(rng.integers(1, 13)))


def random_string_text(rng: np.random.Generator, glyphs: str) -> tuple[str, str]:
    """A (kind, text) of random ``glyphs`` in a sign-like shape: one to three groups of
    one to five characters joined by "+", "-" or a space."""
    groups = [
        "".join(glyphs[int(i)] for i in rng.integers(0, len(glyphs), rng.integers(1, 6)))
        for _ in range(int(rng.integers(1, 4)))
    ]
    text = groups[0]
    for group in groups[1:]:
        text += "+- "[int(rng.integers(3))] + group
    kind = str(rng.choice(["mileage", "location", "equipment", "refuge"]))
    return kind, text


def train_text_filter() -> Callable[[str], bool]:
    """True for texts of the generator's *train* split (families of the scenario routes
    and one in five by hash are test: :mod:`minesim.signs.synth.world`)."""
    from minesim.signs.synth.world import (
        DEFAULT_SCENARIOS,
        scenario_route,
        scenario_test_families,
        split_of_text,
    )

    forced = scenario_test_families([scenario_route(p) for p in DEFAULT_SCENARIOS])
    return lambda text: split_of_text(text, forced) == "train"


def texture_crop(rng: np.random.Generator, kind: str, text: str, finish: Finish) -> UInt8Image:
    """A rectified-crop look-alike of a plate carrying ``text`` (see the module
    docstring), ``CROP_HEIGHT_PX`` tall, then ``finish``-ed."""
    width_m = plate_width_for_text(text, PLATE_HEIGHT_M, float(rng.uniform(0.6, 1.1)))
    sign = Sign(0, kind, text, 0.0, "left", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0),  # type: ignore[arg-type]
                width_m, PLATE_HEIGHT_M, 1.8)
    tex = render_sign_texture(sign, px_per_m=TEXTURE_PX_PER_M).astype(np.float32)
    th, tw = tex.shape[:2]
    # Dirt: a few soft dark blotches.
    for _ in range(int(rng.integers(0, 4))):
        mask = np.zeros((th, tw), np.float32)
        centre = (int(rng.integers(0, tw)), int(rng.integers(0, th)))
        axes = (int(rng.integers(5, 40)), int(rng.integers(4, 20)))
        cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1.0, -1)
        mask = cv2.GaussianBlur(mask, (0, 0), 4.0)[..., None] * rng.uniform(0.2, 0.7)
        tex = tex * (1 - mask) + mask * np.array([60, 50, 35], np.float32)
    # Source quad: the inset rectangle with corner jitter (detector error).
    inset = float(rng.uniform(0.0, 0.14)) * th  # whole plate (label crops) to 14 % inset
    jitter = rng.normal(0.0, 0.03 * th, size=(4, 2))
    src = np.array([[inset, inset], [tw - inset, inset], [tw - inset, th - inset],
                    [inset, th - inset]], np.float32) + jitter.astype(np.float32)
    plate_px = float(rng.uniform(12.0, 60.0))  # plate height in the camera image
    out_h = CROP_HEIGHT_PX
    out_w = round(out_h * (tw - 2 * inset) / (th - 2 * inset))
    small_h = max(4, round(plate_px * (th - 2 * inset) / th))
    small_w = max(8, round(small_h * out_w / out_h))
    dst = np.array([[0, 0], [small_w, 0], [small_w, small_h], [0, small_h]], np.float32)
    # Down to the camera's resolution (area average), then up like the rectifier does.
    h_mat = cv2.getPerspectiveTransform(src, dst)
    blurred = cv2.GaussianBlur(tex, (0, 0), max(0.5, 0.5 * th / plate_px))
    small = cv2.warpPerspective(blurred, h_mat, (small_w, small_h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
    # Lighting: exposure gain, gamma, a horizontal falloff, dust veil.
    gain = rng.uniform(0.35, 1.2)
    gamma = rng.uniform(0.7, 1.4)
    small = 255.0 * np.power(np.clip(small / 255.0, 0, 1), gamma) * gain
    ramp = np.linspace(1.0, rng.uniform(0.5, 1.0), small_w, dtype=np.float32)
    small = small * (ramp if rng.random() < 0.5 else ramp[::-1])[None, :, None]
    dust = rng.uniform(0.0, 0.3)
    small = small * (1 - dust) + dust * rng.uniform(30, 120) * np.array([1.0, 0.97, 0.9])
    small = small + rng.normal(0.0, rng.uniform(1.0, 8.0), size=small.shape)
    crop = cv2.resize(np.clip(small, 0, 255).astype(np.float32), (out_w, out_h),
                      interpolation=cv2.INTER_LINEAR)
    return finish(rng, crop)


def texture_pool(rng: np.random.Generator, n: int, keep: Callable[[str], bool], glyphs: str,
                 finish: Finish, random_share: float = 0.5) -> list[TextCrop]:
    """``n`` texture crops: sign-style texts and (``random_share`` of the draws) random
    strings of ``glyphs``, each kept only if ``keep(text)``."""
    samples: list[TextCrop] = []
    while len(samples) < n:
        if rng.random() < random_share:
            kind, text = random_string_text(rng, glyphs)
        else:
            kind, text = random_sign_text(rng)
        if keep(text):
            samples.append(TextCrop(texture_crop(rng, kind, text, finish), text))
    return samples
