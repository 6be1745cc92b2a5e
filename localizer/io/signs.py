"""Read a sign-image set (the ``minesim signs`` output format) into typed frozen values.

A set folder holds, per split (``train`` or ``test``):

* ``frames_<split>.jsonl``: one JSON object a line, one frame each: ``id``, ``image``
  (path relative to the folder), ``route``, ``width_px``, ``height_px``, ``K`` (3×3
  OpenCV intrinsics), ``T_world_cam`` (4×4, camera (OpenCV axes) → map frame), and
  optionally ``kind`` (target, pair, negative), ``plates``, ``augment``, ``lighting``.
  Each plate in view: ``sign_id``, ``text``, ``corners_px`` (4×2, TL TR BR BL, or null
  when part of the plate is behind the camera), ``corners_world_m`` (4×3, the same
  order), ``range_m``, ``bearing_deg`` (off the plate's normal), ``height_px``,
  ``truncated`` (cut by the image border), ``occluded``, ``readable``, and optionally
  ``unoccluded_fraction`` (default 1), ``label_index`` (null: not labelled),
  ``contrast_dn`` (text contrast in image grey levels), ``kind``, ``dirt``
  (``strength`` in [0, 1]), ``crop`` (path of its ``rec_<split>.txt`` crop);
* ``images/<split>/``: the frames, any format OpenCV decodes (8-bit colour);
* ``rec_<split>.txt`` + ``crops/<split>/``: rectified plate crops and their texts
  (PaddleOCR recognition format, ``<path>\\t<text>`` a line);
* ``maps/<route>/``: each route's prior map (:func:`~localizer.io.prior_map.load_prior_map`).

Other keys are ignored. Any problem raises :class:`~localizer.errors.DatasetError` naming
the file, the line (and plate) and what is wrong. Pixel data is decoded in one place,
:func:`localizer.io.images.read_rgb`: (H, W, 3) uint8 RGB. Frames are read lazily, one image at a
time (:meth:`SignSet.frames`); labels, maps and dictionaries up front.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from localizer.errors import DatasetError, MapError
from localizer.io.images import read_rgb
from localizer.io.prior_map import load_prior_map
from localizer.map import PriorMap
from localizer.perception.dictionary import SignDictionary
from localizer.types import CameraInfo

UInt8Image = np.ndarray  # (H, W, 3) uint8 RGB


@dataclass(frozen=True, eq=False)
class GroundTruthPlate:
    """One plate in view of a frame, as the set labels it (arrays read-only)."""

    sign_id: int
    text: str
    corners_px: np.ndarray  # (4, 2) image corners TL, TR, BR, BL [px]
    corners_world_m: np.ndarray  # (4, 3) the same corners in the map frame [m]
    range_m: float  # camera to plate centre
    bearing_deg: float  # viewing direction off the plate's normal
    height_px: float  # the plate's height in the image
    truncated: bool  # cut by the image border
    occluded: bool
    unoccluded_fraction: float  # share of the plate not hidden, in [0, 1]
    readable: bool  # the set's verdict: a reader should read its text
    labelled: bool  # carries a detection label (else: in view but not labelled)
    contrast_dn: float  # text contrast in image grey levels (0 when not given)
    kind: str = ""  # sign kind (mileage, location, ...), "" when not given
    dirt_strength: float | None = None  # None: a clean plate
    crop: str | None = None  # its crop in rec_<split>.txt, relative to the set folder


@dataclass(frozen=True)
class ImageConditions:
    """How a frame was degraded and lit, where the set says (defaults: not degraded)."""

    motion_blur_px: float = 0.0
    dust_density_1_m: float = 0.0  # extinction of the dust haze [1/m]
    exposure_gain: float = 1.0
    headlamp_power: tuple[float, ...] = (1.0, 1.0)  # per headlamp, 1 = nominal


@dataclass(frozen=True, eq=False)
class FrameLabel:
    """Everything ``frames_<split>.jsonl`` says about one frame (no pixels)."""

    frame_id: str
    image_path: Path  # the set folder joined with the record's ``image``
    camera: CameraInfo  # intrinsics; T_body_cam the identity (frames carry no body)
    T_world_cam: np.ndarray  # (4, 4) camera (OpenCV axes) → map frame
    route: str
    kind: str  # target, pair, negative ("" when not given)
    plates: tuple[GroundTruthPlate, ...]  # those with image corners
    conditions: ImageConditions


@dataclass(frozen=True, eq=False)
class SignFrame:
    """One frame with its pixels and its route's prior map and dictionary."""

    frame_id: str
    image: UInt8Image  # (H, W, 3) uint8 RGB
    camera: CameraInfo
    T_world_cam: np.ndarray  # (4, 4) camera (OpenCV axes) → map frame
    route: str
    kind: str
    plates: tuple[GroundTruthPlate, ...]
    conditions: ImageConditions
    prior_map: PriorMap  # the route's (one object per route, shared by its frames)
    dictionary: SignDictionary  # SignDictionary.from_map(prior_map), shared likewise


@dataclass(frozen=True, eq=False)
class CropSample:
    """A rectified plate crop and its true text (one line of ``rec_<split>.txt``)."""

    path: str  # relative to the set folder
    text: str
    image: UInt8Image  # (H, W, 3) uint8 RGB


@dataclass(frozen=True, eq=False)
class SignSet:
    """The labels of one split of a set, with every route's prior map and dictionary."""

    root: Path
    split: str
    labels: tuple[FrameLabel, ...]
    prior_maps: Mapping[str, PriorMap]  # by route, for the routes of ``labels``
    dictionaries: Mapping[str, SignDictionary]  # by route
    # crop path (relative) → route of the frame it was cut from, for every plate of
    # ``labels`` with a crop (also those without image corners)
    crop_routes: Mapping[str, str] = field(repr=False)

    def frames(self) -> Iterator[SignFrame]:
        """The frames in file order, each image read when its frame is reached."""
        for label in self.labels:
            yield SignFrame(
                frame_id=label.frame_id, image=read_rgb(label.image_path),
                camera=label.camera, T_world_cam=label.T_world_cam, route=label.route,
                kind=label.kind, plates=label.plates, conditions=label.conditions,
                prior_map=self.prior_maps[label.route],
                dictionary=self.dictionaries[label.route],
            )

    @property
    def rec_file(self) -> Path:
        return self.root / f"rec_{self.split}.txt"


def read_sign_set(root: str | Path, split: str = "test", limit: int | None = None) -> SignSet:
    """The labels of ``root``'s ``split`` (the first ``limit`` frames when given and > 0)
    with the prior map and dictionary of each of their routes. Every line of the frames
    file is parsed and checked, also past ``limit``."""
    root = Path(root)
    path = root / f"frames_{split}.jsonl"
    if not path.is_file():
        raise DatasetError(f"{path}: not found (is {root} a sign-image set folder?)")
    labelled: list[tuple[FrameLabel, list[str]]] = []
    with path.open(encoding="utf-8") as fh:
        for line_no, line in enumerate(fh, 1):
            if not line.strip():
                continue
            where = f"{path}:{line_no}"
            try:
                record = json.loads(line)
            except json.JSONDecodeError as err:
                raise DatasetError(f"{where}: not valid JSON ({err})") from None
            if not isinstance(record, dict):
                raise DatasetError(f"{where}: not a JSON object")
            labelled.append(_frame_label(root, record, where))
    if limit is not None and limit > 0:
        labelled = labelled[:limit]
    labels = [label for label, _ in labelled]
    crop_routes = {crop: label.route for label, crops in labelled for crop in crops}
    prior_maps: dict[str, PriorMap] = {}
    dictionaries: dict[str, SignDictionary] = {}
    for route in sorted({label.route for label in labels}):
        map_dir = root / "maps" / route
        try:
            prior_maps[route] = load_prior_map(map_dir)
            dictionaries[route] = SignDictionary.from_map(prior_maps[route])
        except (MapError, ValueError) as err:
            raise DatasetError(f"{map_dir}: no usable prior map for route {route!r}: {err}"
                               ) from None
    return SignSet(root, split, tuple(labels), prior_maps, dictionaries, crop_routes)


def read_crop_samples(root: str | Path, split: str) -> tuple[CropSample, ...]:
    """Every crop of ``root/rec_<split>.txt`` with its text, in file order (blank lines
    skipped). DatasetError for a missing file, a line without a tab or text, or a crop
    that does not decode."""
    root = Path(root)
    path = root / f"rec_{split}.txt"
    if not path.is_file():
        raise DatasetError(f"{path}: not found (is {root} a sign-image set folder?)")
    samples = []
    for line_no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        rel, tab, text = line.partition("\t")
        if not tab or not rel or not text:
            raise DatasetError(f"{path}:{line_no}: expected '<crop path>\\t<text>', "
                               f"got {line!r}")
        try:
            image = read_rgb(root / rel)
        except DatasetError as err:
            raise DatasetError(f"{path}:{line_no}: {err}") from None
        samples.append(CropSample(rel, text, image))
    return tuple(samples)


# --------------------------------------------------------------------------- parsing


_MISSING = object()


def _get(obj: Mapping[str, Any], key: str, where: str, default: Any = _MISSING) -> Any:
    value = obj.get(key, default)
    if value is _MISSING:
        raise DatasetError(f"{where}: missing field {key!r}")
    return value


def _number(obj: Mapping[str, Any], key: str, where: str, default: Any = _MISSING) -> float:
    value = _get(obj, key, where, default)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise DatasetError(f"{where}: field {key!r}: not a number: {value!r}") from None
    if not math.isfinite(number):
        raise DatasetError(f"{where}: field {key!r}: not finite: {value!r}")
    return number


def _flag(obj: Mapping[str, Any], key: str, where: str) -> bool:
    value = _get(obj, key, where)
    if not isinstance(value, bool):
        raise DatasetError(f"{where}: field {key!r}: not true/false: {value!r}")
    return value


def _array(obj: Mapping[str, Any], key: str, shape: tuple[int, ...], where: str) -> np.ndarray:
    value = _get(obj, key, where)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape or not np.all(np.isfinite(array)):
        raise DatasetError(f"{where}: field {key!r}: not a finite "
                           f"{'x'.join(map(str, shape))} array: {value!r}")
    array.setflags(write=False)
    return array


def _frame_label(root: Path, record: Mapping[str, Any], where: str
                 ) -> tuple[FrameLabel, list[str]]:
    """The frame of one record, and the crop paths of all its plates."""
    K = _array(record, "K", (3, 3), where)
    width = _number(record, "width_px", where)
    height = _number(record, "height_px", where)
    if width != int(width) or height != int(height) or width <= 0 or height <= 0:
        raise DatasetError(f"{where}: image size {width} x {height}: not positive integers")
    camera = CameraInfo(int(width), int(height), K, np.eye(4))
    raw_plates = _get(record, "plates", where, [])
    if not isinstance(raw_plates, list):
        raise DatasetError(f"{where}: field 'plates': not a list")
    plates, crops = [], []
    for index, raw in enumerate(raw_plates):
        at = f"{where}: plate {index}"
        if not isinstance(raw, dict):
            raise DatasetError(f"{at}: not a JSON object")
        if raw.get("crop"):
            crops.append(str(raw["crop"]))
        if raw.get("corners_px") is None:
            # Part of the plate is behind the camera (no image corners): nothing to match
            # a detection against; such a plate fills the frame and touches its border.
            continue
        plates.append(_plate(raw, at))
    augment = _get(record, "augment", where, {}) or {}
    lighting = _get(record, "lighting", where, {}) or {}
    try:
        conditions = ImageConditions(
            motion_blur_px=float(augment.get("motion_blur_px", 0.0)),
            dust_density_1_m=float(augment.get("dust_density_1_m", 0.0)),
            exposure_gain=float(augment.get("exposure_gain", 1.0)),
            headlamp_power=tuple(float(p) for p in lighting.get("headlamp_power", (1.0, 1.0))),
        )
    except (AttributeError, TypeError, ValueError) as err:
        raise DatasetError(f"{where}: fields 'augment'/'lighting': malformed ({err})") from None
    label = FrameLabel(
        frame_id=str(_get(record, "id", where)),
        image_path=root / str(_get(record, "image", where)),
        camera=camera, T_world_cam=_array(record, "T_world_cam", (4, 4), where),
        route=str(_get(record, "route", where)), kind=str(record.get("kind", "")),
        plates=tuple(plates), conditions=conditions,
    )
    return label, crops


def _plate(raw: Mapping[str, Any], where: str) -> GroundTruthPlate:
    dirt = raw.get("dirt")
    if dirt and not isinstance(dirt, dict):
        raise DatasetError(f"{where}: field 'dirt': not a JSON object")
    try:
        sign_id = int(_get(raw, "sign_id", where))
    except (TypeError, ValueError):
        raise DatasetError(f"{where}: field 'sign_id': not an integer") from None
    return GroundTruthPlate(
        sign_id=sign_id, text=str(_get(raw, "text", where)),
        corners_px=_array(raw, "corners_px", (4, 2), where),
        corners_world_m=_array(raw, "corners_world_m", (4, 3), where),
        range_m=_number(raw, "range_m", where),
        bearing_deg=_number(raw, "bearing_deg", where),
        height_px=_number(raw, "height_px", where),
        truncated=_flag(raw, "truncated", where), occluded=_flag(raw, "occluded", where),
        unoccluded_fraction=_number(raw, "unoccluded_fraction", where, 1.0),
        readable=_flag(raw, "readable", where),
        labelled=raw.get("label_index") is not None,
        contrast_dn=_number(raw, "contrast_dn", where) if raw.get("contrast_dn") else 0.0,
        kind=str(raw.get("kind") or ""),
        dirt_strength=_number(dirt, "strength", where, 0.0) if dirt else None,
        crop=str(raw["crop"]) if raw.get("crop") else None,
    )
