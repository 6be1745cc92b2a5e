"""Train the CRNN sign-text recognizer on ``minesim signs`` crops; export it to ONNX.

    .venv/bin/python tools/train_crnn.py train DATA [DATA ...] [--steps 3000] [--seed 0]
        [-o localizer/assets/models/crnn_signs.onnx]
    .venv/bin/python tools/train_crnn.py eval /tmp/signs_eval [--model PATH] [--no-rapidocr]

``train``: DATA are ``minesim signs --split train`` directories (their ``rec_train.txt``
crops). Training mixes those crops (augmented: random affine, crop jitter, blur, noise,
contrast) with plate textures rendered by ``minesim.signs.texture``, degraded the way the
camera degrades plates (low resolution, perspective, dirt, exposure, dust, blur, noise,
JPEG), for sign-template texts and for random strings (so the GRU learns glyphs, not
the training texts' spelling); every texture text must be of the generator's *train*
split, so no held-out text family is ever seen. A validation split by sign text (one text in ten,
by hash) is held out of both and reported as CER while training; the checkpoint with the
lowest validation CER is exported. CPU only, deterministic for a seed and thread count.

``eval``: corpus CER and exact match of the CRNN and of rapidocr's recognizer on a
held-out set's ``rec_test.txt`` crops, raw and after the per-route domain dictionary
(``maps/<route>/dictionary.txt``), and mean latency per crop (one thread). Texts are
compared in the dictionary's normalized form (upper case, no white space): rapidocr
drops spaces that the plates carry.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from rapidfuzz.distance import Levenshtein
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from crnn_model import Crnn, export_onnx

from localizer.perception.crnn import (
    ALPHABET,
    DEFAULT_MODEL_PATH,
    CrnnRecognizer,
    ctc_greedy_decode,
    preprocess_crops,
)

UInt8Image = np.ndarray
CHAR_INDEX = {c: i + 1 for i, c in enumerate(ALPHABET)}  # class 0 is the CTC blank
VAL_MODULUS = 10  # crc32(text) % VAL_MODULUS == 0 -> validation


# --------------------------------------------------------------------------- data


@dataclass(frozen=True, slots=True)
class Sample:
    image: UInt8Image  # (H, W, 3) uint8 RGB crop
    text: str


def read_rec_file(root: Path, name: str) -> list[Sample]:
    """The crops and texts of ``root/name`` (PaddleOCR recognition format)."""
    label_file = root / name
    if not label_file.is_file():
        raise FileNotFoundError(f"no {name} in {root} (a 'minesim signs' output directory?)")
    samples = []
    for line_no, line in enumerate(label_file.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        rel, _, text = line.partition("\t")
        bad = sorted(set(text) - set(ALPHABET))
        if not text or bad:
            raise ValueError(f"{label_file}:{line_no}: text {text!r} has characters {bad}"
                             " outside the CRNN alphabet")
        bgr = cv2.imread(str(root / rel), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"{label_file}:{line_no}: cannot read image {root / rel}")
        samples.append(Sample(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), text))
    return samples


def is_validation_text(text: str) -> bool:
    return zlib.crc32(text.encode("utf-8")) % VAL_MODULUS == 0


def encode(text: str) -> list[int]:
    return [CHAR_INDEX[c] for c in text]


# --------------------------------------------------------------------------- augmentation


def augment_crop(rng: np.random.Generator, image: UInt8Image,
                 photometric: bool = True) -> UInt8Image:
    """A random variant of a rectified crop: affine jitter, crop jitter and (if
    ``photometric``) blur, contrast, noise. Geometry stays small: plates are upright."""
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
    if photometric:
        return _photometric(rng, img)
    return np.clip(img, 0, 255).astype(np.uint8)


def _photometric(rng: np.random.Generator, img: np.ndarray) -> UInt8Image:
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
    if rng.random() < 0.3:
        quality = int(rng.integers(30, 90))
        ok, data = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if ok:
            out = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    return out


# --------------------------------------------------------------------------- texture crops


_LOCATION_LETTERS = "SNEWBCDMT"
_EQUIPMENT = ("PUMP P-{:02d}", "FAN F-{:d}", "BELT B{:02d}", "VALVE V-{:02d}", "TR-{:03d}",
              "SUBSTN {:d}", "CONV C-{:d}", "DOOR D-{:02d}", "XC-{:02d}")
_NAMED = {"refuge": "REFUGE R{:d}", "escape": "ESCAPE EXIT {:d}",
          "junction": "JUNCTION J{:d}"}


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


def train_text_filter() -> Callable[[str], bool]:
    """True for texts of the generator's *train* split (families of the scenario routes
    and one in five by hash are test: minesim.signs.synth.world)."""
    from minesim.signs.synth.world import (
        DEFAULT_SCENARIOS,
        scenario_route,
        scenario_test_families,
        split_of_text,
    )

    forced = scenario_test_families([scenario_route(p) for p in DEFAULT_SCENARIOS])
    return lambda text: split_of_text(text, forced) == "train"


def texture_crop(rng: np.random.Generator, kind: str, text: str) -> UInt8Image:
    """A rectified-crop look-alike of a plate carrying ``text``: its texture, cut like
    the crops are (0-14 % inset, corners jittered), seen from 2-14 m (plate 12-60 px tall),
    dirty, unevenly lit, dusty, blurred, noisy."""
    from minesim.signs.model import Sign
    from minesim.signs.texture import plate_width_for_text, render_sign_texture

    height_m = 0.3
    width_m = plate_width_for_text(text, height_m, float(rng.uniform(0.6, 1.1)))
    sign = Sign(0, kind, text, 0.0, "left", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0),  # type: ignore[arg-type]
                width_m, height_m, 1.8)
    tex = render_sign_texture(sign, px_per_m=200.0).astype(np.float32)  # 60 px tall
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
    inset = float(rng.uniform(0.0, 0.14)) * th  # whole plate (label crops) to 12 % inset
    jitter = rng.normal(0.0, 0.03 * th, size=(4, 2))
    src = np.array([[inset, inset], [tw - inset, inset], [tw - inset, th - inset],
                    [inset, th - inset]], np.float32) + jitter.astype(np.float32)
    plate_px = float(rng.uniform(12.0, 60.0))  # plate height in the camera image
    out_h = 48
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
    return _photometric(rng, crop)


_GLYPHS = ALPHABET[ALPHABET.index("0"):]  # digits and letters


def random_string_text(rng: np.random.Generator) -> tuple[str, str]:
    """A (kind, text) of random characters in a sign-like shape: one to three groups of
    one to five letters or digits joined by "+", "-" or a space. Without these the GRU
    learns the training texts' spelling (reading "K21+640" for an unseen "K1+550")
    instead of the glyphs."""
    groups = [
        "".join(_GLYPHS[int(i)] for i in rng.integers(0, len(_GLYPHS), rng.integers(1, 6)))
        for _ in range(int(rng.integers(1, 4)))
    ]
    text = groups[0]
    for group in groups[1:]:
        text += "+- "[int(rng.integers(3))] + group
    kind = str(rng.choice(["mileage", "location", "equipment", "refuge"]))
    return kind, text


def texture_pool(rng: np.random.Generator, n: int, keep: Callable[[str], bool],
                 random_share: float = 0.5) -> list[Sample]:
    """``n`` texture crops: sign-template texts and (``random_share``) random strings,
    each kept only if ``keep(text)``."""
    samples: list[Sample] = []
    while len(samples) < n:
        make = random_string_text if rng.random() < random_share else random_sign_text
        kind, text = make(rng)
        if keep(text):
            samples.append(Sample(texture_crop(rng, kind, text), text))
    return samples


# --------------------------------------------------------------------------- training


@dataclass(frozen=True, slots=True)
class TrainConfig:
    steps: int = 3000
    batch: int = 32
    lr: float = 3e-3  # peak of the warm-up + cosine schedule
    seed: int = 0
    threads: int = 1  # torch intra-op threads; 2 on a shared 2-core machine spins (3-10x slower)
    real_share: float = 0.35  # share of each batch drawn from rendered crops (rest: textures)
    eval_every: int = 250


@dataclass(frozen=True, slots=True)
class TrainResult:
    model: Crnn
    losses: list[float]  # per step
    val_cer: list[tuple[int, float]]  # (step, CER) at each validation
    best_step: int


def make_batch(rng: np.random.Generator, real: Sequence[Sample], synthetic: Sequence[Sample],
               config: TrainConfig) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    n_real = round(config.batch * config.real_share) if real else 0
    picks = [real[int(i)] for i in rng.integers(0, len(real), n_real)] if n_real else []
    if synthetic:
        picks += [synthetic[int(i)] for i in rng.integers(0, len(synthetic),
                                                          config.batch - n_real)]
    # Texture crops were degraded photometrically when rendered: geometry only here (a
    # second pass leaves many unreadable, which slows learning).
    images = [augment_crop(rng, s.image, photometric=k < n_real) for k, s in enumerate(picks)]
    x = torch.from_numpy(preprocess_crops(images))
    targets = torch.tensor([c for s in picks for c in encode(s.text)], dtype=torch.long)
    lengths = torch.tensor([len(s.text) for s in picks], dtype=torch.long)
    return x, targets, lengths


def corpus_cer(reads: Sequence[str], truths: Sequence[str]) -> float:
    edits = sum(Levenshtein.distance(r, t) for r, t in zip(reads, truths, strict=True))
    return edits / max(1, sum(len(t) for t in truths))


@torch.no_grad()
def predict(model: Crnn, images: Sequence[UInt8Image], batch: int = 128) -> list[str]:
    model.eval()
    texts: list[str] = []
    for i in range(0, len(images), batch):
        x = torch.from_numpy(preprocess_crops(images[i:i + batch]))
        probs = torch.softmax(model(x), dim=-1).numpy()
        texts += [ctc_greedy_decode(p).text for p in probs]
    return texts


def train(config: TrainConfig, real: Sequence[Sample], synthetic: Sequence[Sample],
          val: Sequence[Sample], log: Callable[[str], None] = print) -> TrainResult:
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


def cmd_train(args: argparse.Namespace) -> None:
    config = TrainConfig(steps=args.steps, batch=args.batch, lr=args.lr, seed=args.seed,
                         threads=args.threads, eval_every=args.eval_every)
    t0 = time.perf_counter()
    samples = [s for root in args.data for s in read_rec_file(root, "rec_train.txt")]
    val = [s for s in samples if is_validation_text(s.text)]
    real = [s for s in samples if not is_validation_text(s.text)]
    keep_train = train_text_filter()
    val_texts = {s.text for s in val}
    rng = np.random.default_rng([args.seed, 1])
    synthetic = texture_pool(rng, args.textures,
                             lambda t: keep_train(t) and t not in val_texts
                             and not is_validation_text(t))
    print(f"{len(real)} training crops ({len({s.text for s in real})} texts), {len(val)}"
          f" validation crops ({len(val_texts)} texts), {len(synthetic)} texture crops"
          f" ({time.perf_counter() - t0:.0f} s to load)")
    result = train(config, real, synthetic, val)
    minutes = (time.perf_counter() - t0) / 60.0
    write_onnx(result.model, args.output)
    summary = {"data": [str(d) for d in args.data], "train_crops": len(real),
               "val_crops": len(val), "texture_crops": len(synthetic), "steps": config.steps,
               "batch": config.batch, "seed": config.seed, "threads": config.threads,
               "best_step": result.best_step, "val_cer": result.val_cer,
               "minutes": round(minutes, 1), "onnx_bytes": args.output.stat().st_size}
    print(json.dumps(summary))
    print(f"wrote {args.output} ({summary['onnx_bytes'] / 1e6:.2f} MB) after {minutes:.1f} min")


# --------------------------------------------------------------------------- evaluation


def _route_of_crops(root: Path) -> dict[str, str]:
    routes: dict[str, str] = {}
    with open(root / "frames_test.jsonl", encoding="utf-8") as f:
        for line in f:
            frame = json.loads(line)
            for plate in frame["plates"]:
                if plate.get("crop"):
                    routes[plate["crop"]] = frame["route"]
    return routes


def cmd_eval(args: argparse.Namespace) -> None:
    from localizer.perception.dictionary import SignDictionary, normalize_text
    from localizer.perception.recognize import RapidOcrRecognizer

    root: Path = args.data
    lines = [ln.split("\t") for ln in (root / "rec_test.txt").read_text().splitlines() if ln]
    routes = _route_of_crops(root)
    crops = [cv2.cvtColor(cv2.imread(str(root / rel)), cv2.COLOR_BGR2RGB) for rel, _ in lines]
    truths = [normalize_text(t) for _, t in lines]
    dictionaries: dict[str, SignDictionary] = {}
    for rel, _ in lines:
        route = routes[rel]
        if route not in dictionaries:
            texts = (root / "maps" / route / "dictionary.txt").read_text().splitlines()
            dictionaries[route] = SignDictionary([t for t in texts if t.strip()])
    backends: list[tuple[str, object]] = [("crnn", CrnnRecognizer(args.model, num_threads=1))]
    if not args.no_rapidocr:
        backends.append(("rapidocr", RapidOcrRecognizer()))
    print(f"{len(crops)} crops from {root} ({len(dictionaries)} route dictionaries)")
    print(f"{'backend':<10s} {'CER raw':>8s} {'exact raw':>10s} {'CER dict':>9s}"
          f" {'exact dict':>11s} {'rejected':>9s} {'wrong':>6s} {'conf<0.5':>9s} {'ms/crop':>8s}")
    for name, backend in backends:
        backend.recognize(crops[:2])  # warm-up: session build, first-call allocation
        reads, confidences, times = [], [], []
        for crop in crops:  # one crop per call: the latency a frame with one plate sees
            t = time.perf_counter()
            read = backend.recognize([crop])[0]
            times.append(time.perf_counter() - t)
            reads.append(read.text)
            confidences.append(read.confidence)
        # Reads the sign reader would drop (ReaderParams.min_confidence = 0.5).
        unsure = sum(c < 0.5 for c in confidences)
        raw = [normalize_text(r) for r in reads]
        corrected, rejected = [], 0
        for (rel, _), read in zip(lines, reads, strict=True):
            match = dictionaries[routes[rel]].correct(read)
            rejected += not match.text
            corrected.append(normalize_text(match.text))
        exact_raw = np.mean([r == t for r, t in zip(raw, truths, strict=True)])
        exact_dict = np.mean([r == t for r, t in zip(corrected, truths, strict=True)])
        wrong = sum(bool(r) and r != t for r, t in zip(corrected, truths, strict=True))
        print(f"{name:<10s} {100 * corpus_cer(raw, truths):7.2f}% {100 * exact_raw:9.2f}%"
              f" {100 * corpus_cer(corrected, truths):8.2f}% {100 * exact_dict:10.2f}%"
              f" {rejected:9d} {wrong:6d} {unsure:9d} {1000 * np.mean(times):8.2f}")
        if args.show_errors:
            for (rel, truth), read, conf, fixed in zip(lines, reads, confidences, corrected,
                                                       strict=True):
                if normalize_text(read) != normalize_text(truth):
                    print(f"    {rel}: {truth!r} read {read!r} ({conf:.2f}) -> {fixed!r}")
            print(f"    latency ms/crop: median {1000 * np.median(times):.2f},"
                  f" p95 {1000 * np.percentile(times, 95):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train", help="train on minesim signs crops and export ONNX")
    p.add_argument("data", type=Path, nargs="+")
    p.add_argument("-o", "--output", type=Path, default=DEFAULT_MODEL_PATH)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--textures", type=int, default=6000, help="texture crops to render")
    p.add_argument("--eval-every", type=int, default=250)
    p.set_defaults(func=cmd_train)
    e = sub.add_parser("eval", help="CER, exact match and latency on a held-out set")
    e.add_argument("data", type=Path)
    e.add_argument("--model", type=Path, default=DEFAULT_MODEL_PATH)
    e.add_argument("--no-rapidocr", action="store_true")
    e.add_argument("--show-errors", action="store_true")
    e.set_defaults(func=cmd_eval)
    args = parser.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
