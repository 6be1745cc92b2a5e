"""Sign textures: the printed face of a plate, rendered with Pillow and the shipped font.

Colours follow common underground signage: mileage (chainage) markers black on
reflective yellow, location codes white on blue, equipment codes black on white, refuge
and escape-way signs white on green (safe-condition colour, ISO 7010), junction signs white
on blue. Each plate has a contrasting border line inset from its edge.

Size: the text's cap height is :data:`CAP_HEIGHT_FRACTION` of the plate height, so the
default 0.3 m plate carries 0.15 m characters — about 9 px at 10 m for a 640×480 camera
with a 45° vertical field of view (f = 240 / tan 22.5° ≈ 579 px). A plate is at least the
configured width and widens to fit its text (see :func:`plate_width_for_text`).

Orientation: row 0 is the plate's top edge and column 0 its left edge as read from the
roadway; :mod:`minesim.signs.plate` maps pixels to the plate's corners in the world.

Deterministic: the same sign and ``px_per_m`` give the same bytes (for a given Pillow and
FreeType build; no randomness is involved).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

from minesim.errors import MinesimError
from minesim.signs.model import Sign, SignKind

# DejaVu Sans Bold (Bitstream Vera licence beside it): package data of minesim
# (minesim/assets/fonts/), found through importlib.resources; a wheel installs it as a file.
FONT_PATH = Path(str(resources.files("minesim") / "assets" / "fonts" / "DejaVuSans-Bold.ttf"))

CAP_HEIGHT_FRACTION = 0.5  # text cap height / plate height
BORDER_INSET_FRACTION = 0.04  # gap between plate edge and border line / plate height
BORDER_WIDTH_FRACTION = 0.05  # border line width / plate height
SIDE_PADDING_FRACTION = 0.3  # space between border line and text, each side / plate height

DEFAULT_PX_PER_M = 400.0  # texture resolution: a 1.1 m x 0.3 m plate -> 440 x 120 px

# Font size at which text widths are measured (per em); large, so rounding is negligible.
_MEASURE_PX = 1000


@dataclass(frozen=True, slots=True)
class SignStyle:
    """Colours of one kind of plate (sRGB, 0-255)."""

    background_rgb: tuple[int, int, int]
    text_rgb: tuple[int, int, int]


SIGN_STYLES: dict[SignKind, SignStyle] = {
    "mileage": SignStyle(background_rgb=(250, 204, 20), text_rgb=(15, 15, 15)),
    "location": SignStyle(background_rgb=(16, 64, 160), text_rgb=(250, 250, 250)),
    "equipment": SignStyle(background_rgb=(245, 245, 240), text_rgb=(15, 15, 15)),
    "refuge": SignStyle(background_rgb=(0, 130, 70), text_rgb=(250, 250, 250)),
    "escape": SignStyle(background_rgb=(0, 130, 70), text_rgb=(250, 250, 250)),
    "junction": SignStyle(background_rgb=(16, 64, 160), text_rgb=(250, 250, 250)),
}


@lru_cache(maxsize=64)
def _font(size_px: int) -> ImageFont.FreeTypeFont:
    if not FONT_PATH.is_file():
        raise MinesimError(f"sign font missing: {FONT_PATH} (package data of minesim)")
    return ImageFont.truetype(str(FONT_PATH), size_px)


@lru_cache(maxsize=1)
def _cap_height_per_em() -> float:
    """Height of a capital (``H``) above the baseline, as a fraction of the font size."""
    _, top, _, bottom = _font(_MEASURE_PX).getbbox("H", anchor="ls")
    return (bottom - top) / _MEASURE_PX


def text_width_m(text: str, cap_height_m: float) -> float:
    """Inked width of ``text`` set in the sign font with capitals ``cap_height_m`` tall."""
    em_m = cap_height_m / _cap_height_per_em()
    left, _, right, _ = _font(_MEASURE_PX).getbbox(text, anchor="ls")
    return (right - left) / _MEASURE_PX * em_m


def plate_width_for_text(text: str, plate_height_m: float, min_width_m: float) -> float:
    """Plate width [m] that fits ``text`` with border and padding; at least ``min_width_m``.

    Rounded up to whole centimetres, as a sign maker would cut the plate.
    """
    cap = CAP_HEIGHT_FRACTION * plate_height_m
    frame = BORDER_INSET_FRACTION + BORDER_WIDTH_FRACTION + SIDE_PADDING_FRACTION
    needed = text_width_m(text, cap) + 2.0 * frame * plate_height_m
    return max(min_width_m, math.ceil(needed * 100.0 - 1e-9) / 100.0)


def render_sign_texture(sign: Sign, px_per_m: float = DEFAULT_PX_PER_M) -> NDArray[np.uint8]:
    """The plate's printed face as an (H, W, 3) uint8 RGB image, row 0 = top edge.

    ``H = round(height_m * px_per_m)``, ``W = round(width_m * px_per_m)``.
    """
    if not (math.isfinite(px_per_m) and px_per_m > 0):
        raise ValueError(f"px_per_m must be positive and finite, got {px_per_m}")
    width_px = round(sign.width_m * px_per_m)
    height_px = round(sign.height_m * px_per_m)
    if width_px < 8 or height_px < 8:
        raise ValueError(
            f"sign {sign.id} texture would be {width_px}x{height_px} px at {px_per_m} px/m;"
            " need at least 8x8"
        )
    style = SIGN_STYLES[sign.kind]
    image = Image.new("RGB", (width_px, height_px), style.background_rgb)
    draw = ImageDraw.Draw(image)

    # Border line, inset from the edge so the plate's outline stays the background colour.
    inset = round(BORDER_INSET_FRACTION * height_px)
    border = max(1, round(BORDER_WIDTH_FRACTION * height_px))
    draw.rectangle(
        (inset, inset, width_px - 1 - inset, height_px - 1 - inset),
        outline=style.text_rgb,
        width=border,
    )

    # Text: capitals CAP_HEIGHT_FRACTION of the plate tall, centred; shrunk only if a caller
    # made the plate narrower than plate_width_for_text asks.
    cap_px = CAP_HEIGHT_FRACTION * height_px
    font_px = max(1, round(cap_px / _cap_height_per_em()))
    available_px = width_px - 2 * (inset + border) - 2 * 0.1 * height_px
    left, _, right, _ = _font(font_px).getbbox(sign.text, anchor="ls")
    if right - left > available_px:
        font_px = max(1, math.floor(font_px * available_px / (right - left)))
        left, _, right, _ = _font(font_px).getbbox(sign.text, anchor="ls")
    cap_px = font_px * _cap_height_per_em()
    # Centre the ink, not the advance: glyphs like "J" overhang their advance box.
    x = round((width_px - (right - left)) / 2.0 - left)
    baseline = round((height_px + cap_px) / 2.0)
    draw.text((x, baseline), sign.text, fill=style.text_rgb, font=_font(font_px), anchor="ls")
    return np.asarray(image, dtype=np.uint8)
