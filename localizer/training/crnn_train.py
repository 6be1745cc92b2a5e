"""Training the CRNN sign-text recognizer (seed §2.3.1) with CTC, on CPU.

Training mixes two kinds of samples, each anything with an ``image`` ((H, W, 3) uint8 RGB
crop) and a ``text`` (:class:`TextSample`):

* **real** crops (rectified plates of rendered frames, :func:`read_training_crops`),
  augmented here geometrically (:func:`augment_crop`: crop jitter, small affine) and
  photometrically (:func:`photometric`: lower resolution, blur, motion blur, contrast,
  brightness, tint, noise, JPEG);
* **synthetic** crops the caller renders (e.g. plate textures already degraded with
  :func:`photometric`), augmented geometrically only: a second photometric pass leaves
  many unreadable.

Each batch draws ``real_share`` of its samples from the real crops, the rest from the
synthetic ones. A validation set (:func:`is_validation_text`: one text in
``VAL_MODULUS``, by CRC-32 of the text, so no text is on both sides) is read every
``eval_every`` steps and at the end; the weights of the step with the lowest validation
CER are kept. The optimizer is AdamW with a linear warm-up (the first 5 % of the steps)
then cosine decay to 2 % of ``lr``; gradients are clipped at norm 5.

Deterministic: for one seed, thread count, torch build and the same samples in the same
order, :func:`train` gives the same weights (``torch.use_deterministic_algorithms``; all
randomness from ``numpy.random.default_rng(seed)`` and ``torch.manual_seed(seed)``).

:func:`train_recognizer` is one whole run: the crops of sign-set folders split into real
and validation crops, the synthetic crops a caller's :data:`TextureSource` renders (no
validation texts among them), :func:`train`, the ONNX export.
"""

from __future__ import annotations

import math
import os
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
import torch
from torch import nn

from localizer.errors import DatasetError
from localizer.io.images import decode_jpeg, encode_jpeg
from localizer.io.signs import CropSample, read_crop_samples
from localizer.perception.crnn import (
    ALPHABET,
    CrnnRecognizer,
    ctc_greedy_decode,
    preprocess_crops,
)
from localizer.training.crnn_eval import corpus_cer
from localizer.training.crnn_model import Crnn, export_onnx
from localizer.training.crnn_params import TrainConfig

UInt8Image = np.ndarray
CHAR_INDEX = {c: i + 1 for i, c in enumerate(ALPHABET)}  # class 0 is the CTC blank
VAL_MODULUS = 10  # crc32(text) % VAL_MODULUS == 0 -> validation
# Characters of random training strings: the alphabet's digits and letters.
RANDOM_TEXT_GLYPHS = ALPHABET[ALPHABET.index("0"):]


class TextSample(Protocol):
    """A crop and its true text."""

    @property
    def image(self) -> UInt8Image: ...  # (H, W, 3) uint8 RGB

    @property
    def text(self) -> str: ...


# --------------------------------------------------------------------------- data


def read_training_crops(root: str | Path, split: str = "train") -> tuple[CropSample, ...]:
    """The crops of ``root/rec_<split>.txt``; DatasetError for a text with characters
    outside the CRNN alphabet (or any reader error)."""
    samples = read_crop_samples(root, split)
    for sample in samples:
        bad = sorted(set(sample.text) - set(ALPHABET))
        if bad:
            raise DatasetError(f"{Path(root) / f'rec_{split}.txt'}: crop {sample.path}: text "
                               f"{sample.text!r} has characters {bad} outside the CRNN alphabet")
    return samples


def is_validation_text(text: str) -> bool:
    return zlib.crc32(text.encode("utf-8")) % VAL_MODULUS == 0


def encode(text: str) -> list[int]:
    return [CHAR_INDEX[c] for c in text]


# --------------------------------------------------------------------------- augmentation


def augment_crop(rng: np.random.Generator, image: UInt8Image,
                 geometry_only: bool = False) -> UInt8Image:
    """A random variant of a rectified crop: crop jitter, small affine and (unless
    ``geometry_only``) :func:`photometric`. Geometry stays small: plates are upright."""
    h, w = image.shape[:2]
    img = image.astype(np.float32)
    # Crop jitter: cut or pad up to 6 % of the height on each side (detector corner error).
    pads = rng.uniform(-0.06, 0.06, size=4) * h
    top, bottom, left, right = (int(p) for p in np.rint(pads))
    img = cv2.copyMakeBorder(img, max(0, top), max(0, bottom), max(0, left), max(0, right),
                             cv2.BORDER_REPLICATE)
    img = img[max(0, -top): img.shape[0] - max(0, -bottom), max(0, -left): img.shape[1]
              - max(0, -right)]
    h, w = img.shape[:2]
    # Small affine: rotation +-2 deg, shear +-0.15, scale +-5 %.
    angle = math.radians(rng.uniform(-2.0, 2.0))
    shear = rng.uniform(-0.15, 0.15)
    scale = rng.uniform(0.95, 1.05)
    a = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    a = scale * a @ np.array([[1.0, shear], [0.0, 1.0]])
    centre = np.array([w / 2.0, h / 2.0])
    m = np.hstack([a, (centre - a @ centre)[:, None]])
    img = cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if not geometry_only:
        return photometric(rng, img)
    return np.clip(img, 0, 255).astype(np.uint8)


def photometric(rng: np.random.Generator, img: np.ndarray) -> UInt8Image:
    """The camera's degradations of a plate crop (float or uint8 RGB in, uint8 out): lower
    resolution, blur, horizontal motion blur, contrast, brightness, tint, noise, JPEG."""
    if rng.random() < 0.4:  # lower resolution (farther plate), back to the crop size
        h, w = img.shape[:2]
        f = rng.uniform(0.3, 0.8)
        small = cv2.resize(img, (max(4, int(w * f)), max(4, int(h * f))),
                           interpolation=cv2.INTER_AREA)
        img = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    if rng.random() < 0.4:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.3, 1.5))
    if rng.random() < 0.2:  # horizontal motion blur
        k = int(rng.integers(2, 6))
        img = cv2.filter2D(img, -1, np.full((1, k), 1.0 / k, dtype=np.float32))
    # Contrast, brightness, per-channel tint.
    gain = rng.uniform(0.6, 1.3) * rng.uniform(0.85, 1.15, size=3)
    img = (img - img.mean()) * rng.uniform(0.5, 1.2) + img.mean()
    img = img * gain + rng.uniform(-30, 30)
    img = img + rng.normal(0.0, rng.uniform(0.0, 10.0), size=img.shape)
    out = np.clip(img, 0, 255).astype(np.uint8)
    if rng.random() < 0.3:  # a JPEG round trip of the RGB crop
        out = decode_jpeg(encode_jpeg(out, int(rng.integers(30, 90))))
    return out


# --------------------------------------------------------------------------- training


@dataclass(frozen=True, slots=True)
class TrainResult:
    model: Crnn
    losses: list[float]  # per step
    val_cer: list[tuple[int, float]]  # (step, CER) at each validation
    best_step: int


def make_batch(rng: np.random.Generator, real: Sequence[TextSample],
               synthetic: Sequence[TextSample], config: TrainConfig
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(images (N, 3, H, W), concatenated targets, target lengths) of one batch."""
    n_real = round(config.batch * config.real_share) if real else 0
    picks = [real[int(i)] for i in rng.integers(0, len(real), n_real)] if n_real else []
    if synthetic:
        picks += [synthetic[int(i)] for i in rng.integers(0, len(synthetic),
                                                          config.batch - n_real)]
    images = [augment_crop(rng, s.image, geometry_only=k >= n_real)
              for k, s in enumerate(picks)]
    x = torch.from_numpy(preprocess_crops(images))
    targets = torch.tensor([c for s in picks for c in encode(s.text)], dtype=torch.long)
    lengths = torch.tensor([len(s.text) for s in picks], dtype=torch.long)
    return x, targets, lengths


@torch.no_grad()
def predict(model: Crnn, images: Sequence[UInt8Image], batch: int = 128) -> list[str]:
    """Greedy CTC reads of ``images`` (the model left in eval mode)."""
    model.eval()
    texts: list[str] = []
    for i in range(0, len(images), batch):
        x = torch.from_numpy(preprocess_crops(images[i:i + batch]))
        probs = torch.softmax(model(x), dim=-1).numpy()
        texts += [ctc_greedy_decode(p).text for p in probs]
    return texts


def train(config: TrainConfig, real: Sequence[TextSample], synthetic: Sequence[TextSample],
          val: Sequence[TextSample], log: Callable[[str], None] = print) -> TrainResult:
    """Train a fresh :class:`~localizer.training.crnn_model.Crnn` (see the module
    docstring); returns it in eval mode with the best validation step's weights (the
    last step's when ``val`` is empty)."""
    torch.manual_seed(config.seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(config.threads)
    rng = np.random.default_rng(config.seed)
    model = Crnn()
    optimizer = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=1e-4)
    warmup = max(1, config.steps // 20)

    def lr_factor(step: int) -> float:  # linear warm-up, then cosine decay to 2 %
        if step < warmup:
            return (step + 1) / warmup
        progress = (step - warmup) / max(1, config.steps - warmup)
        return 0.02 + 0.98 * 0.5 * (1.0 + math.cos(math.pi * progress))

    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lr_factor)
    ctc = nn.CTCLoss(blank=0, zero_infinity=True)
    losses: list[float] = []
    history: list[tuple[int, float]] = []
    best_state, best_cer, best_step = None, math.inf, 0
    t0 = time.perf_counter()
    for step in range(1, config.steps + 1):
        model.train()
        x, targets, lengths = make_batch(rng, real, synthetic, config)
        log_probs = torch.log_softmax(model(x), dim=-1).permute(1, 0, 2)  # (T, N, C)
        input_lengths = torch.full((x.shape[0],), log_probs.shape[0], dtype=torch.long)
        loss = ctc(log_probs, targets, input_lengths, lengths)
        optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimizer.step()
        schedule.step()
        losses.append(float(loss.detach()))
        if val and (step % config.eval_every == 0 or step == config.steps):
            cer = corpus_cer(predict(model, [s.image for s in val]), [s.text for s in val])
            history.append((step, cer))
            if cer <= best_cer:
                best_cer, best_step = cer, step
                best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            log(f"step {step:5d}  loss {np.mean(losses[-config.eval_every:]):.4f}"
                f"  val CER {100 * cer:.2f} %  ({time.perf_counter() - t0:.0f} s)")
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return TrainResult(model, losses, history, best_step or config.steps)


def write_onnx(model: Crnn, path: Path) -> None:
    """Export to a temporary name, check it loads, then rename into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    export_onnx(model, str(tmp))
    CrnnRecognizer(tmp)  # raises if the export is not a usable model
    os.replace(tmp, path)


# --------------------------------------------------------------------------- a whole run

# (rng, n, keep) -> n synthetic crops whose texts all satisfy keep(text), drawn from rng
# only (e.g. minesim.signs.synth.text_crops.texture_pool, finished with photometric).
TextureSource = Callable[[np.random.Generator, int, Callable[[str], bool]],
                         Sequence[TextSample]]


@dataclass(frozen=True, eq=False)
class RecognizerTraining:
    """What :func:`train_recognizer` trained on, found and wrote."""

    data: tuple[Path, ...]
    output: Path  # the ONNX model
    config: TrainConfig
    train_crops: int
    train_texts: int
    val_crops: int
    val_texts: int
    texture_crops: int
    load_seconds: float  # reading the crops and rendering the textures
    seconds: float  # loading and training, not the export [s]
    onnx_bytes: int
    result: TrainResult

    def summary(self) -> dict[str, Any]:
        """The run as JSON-ready figures (``minutes``: :attr:`seconds`, to 0.1 min)."""
        return {"data": [str(d) for d in self.data], "train_crops": self.train_crops,
                "val_crops": self.val_crops, "texture_crops": self.texture_crops,
                "steps": self.config.steps, "batch": self.config.batch,
                "seed": self.config.seed, "threads": self.config.threads,
                "best_step": self.result.best_step, "val_cer": self.result.val_cer,
                "minutes": round(self.seconds / 60.0, 1), "onnx_bytes": self.onnx_bytes}


def train_recognizer(config: TrainConfig, data: Sequence[str | Path], textures: TextureSource,
                     output: Path, log: Callable[[str], None] = print) -> RecognizerTraining:
    """Train on the ``rec_train.txt`` crops of the ``data`` folders (``minesim signs
    --split train`` outputs or :mod:`localizer.training.detector_crops` ones) and write
    the best validation step's model to ``output`` as ONNX (:func:`write_onnx`).

    Crops of validation texts (:func:`is_validation_text`) are the validation set, the
    rest the real samples; ``textures`` renders ``config.textures`` synthetic crops from
    ``numpy.random.default_rng([config.seed, 1])``, keeping only texts that are not
    validation texts (so none is a validation crop's). ``log`` gets one line once the data
    are loaded and :func:`train`'s lines. DatasetError from the crops' reader.
    """
    t0 = time.perf_counter()
    samples = [s for root in data for s in read_training_crops(root, "train")]
    val = [s for s in samples if is_validation_text(s.text)]
    real = [s for s in samples if not is_validation_text(s.text)]
    val_texts = len({s.text for s in val})
    rng = np.random.default_rng([config.seed, 1])
    synthetic = textures(rng, config.textures, lambda t: not is_validation_text(t))
    load_seconds = time.perf_counter() - t0
    train_texts = len({s.text for s in real})
    log(f"{len(real)} training crops ({train_texts} texts), {len(val)}"
        f" validation crops ({val_texts} texts), {len(synthetic)} texture crops"
        f" ({load_seconds:.0f} s to load)")
    result = train(config, real, synthetic, val, log)
    seconds = time.perf_counter() - t0
    write_onnx(result.model, output)
    return RecognizerTraining(
        tuple(Path(d) for d in data), output, config, len(real), train_texts, len(val),
        val_texts, len(synthetic), load_seconds, seconds, output.stat().st_size, result)
