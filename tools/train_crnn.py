"""Train the CRNN sign-text recognizer on ``minesim signs`` crops; export it to ONNX.

    .venv/bin/python tools/train_crnn.py train DATA [DATA ...] [--steps 3000] [--seed 0]
        [-o localizer/assets/models/crnn_signs.onnx]
    .venv/bin/python tools/train_crnn.py eval /tmp/signs_eval [--model PATH] [--no-rapidocr]

``train``: DATA are ``minesim signs --split train`` folders (or ``tools/make_detector_crops.py``
outputs): their ``rec_train.txt`` crops. Crops of validation texts
(:func:`~localizer.training.crnn_train.is_validation_text`) are held out for validation;
the rest are the real samples, mixed with ``--textures`` plate-texture crops
(:mod:`minesim.signs.synth.text_crops`, finished with the trainer's photometric
degradation) whose texts are of the generator's train split and not validation texts.
Training: :func:`localizer.training.crnn_train.train`, on CPU, deterministic for a seed
and thread count; the checkpoint with the lowest validation CER is exported.

``eval``: corpus CER and exact match of the CRNN and of rapidocr's recognizer on a
held-out set's ``rec_test.txt`` crops, raw and after the route's dictionary, and latency
per crop (one thread): :mod:`localizer.training.crnn_eval`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from localizer.errors import DatasetError
from localizer.perception.crnn import (
    DEFAULT_MODEL_PATH,
    CrnnRecognizer,
)
from localizer.training.crnn_eval import read_held_out_crops, score_recognizer
from localizer.training.crnn_params import TrainConfig

# The eval's "unsure" column: reads under this confidence (a report threshold; the sign
# reader's own is ReaderParams.min_confidence).
UNSURE_BELOW = 0.5


def cmd_train(args: argparse.Namespace) -> None:
    # torch only for training: ``eval`` runs without it
    from localizer.training import crnn_train as ct
    from minesim.signs.synth.text_crops import texture_pool, train_text_filter

    config = TrainConfig(steps=args.steps, batch=args.batch, lr=args.lr, seed=args.seed,
                            threads=args.threads, eval_every=args.eval_every)
    t0 = time.perf_counter()
    samples = [s for root in args.data for s in ct.read_training_crops(root, "train")]
    val = [s for s in samples if ct.is_validation_text(s.text)]
    real = [s for s in samples if not ct.is_validation_text(s.text)]
    keep_train = train_text_filter()
    val_texts = {s.text for s in val}
    rng = np.random.default_rng([args.seed, 1])
    synthetic = texture_pool(rng, args.textures,
                             lambda t: keep_train(t) and t not in val_texts
                             and not ct.is_validation_text(t),
                             glyphs=ct.RANDOM_TEXT_GLYPHS, finish=ct.photometric)
    print(f"{len(real)} training crops ({len({s.text for s in real})} texts), {len(val)}"
          f" validation crops ({len(val_texts)} texts), {len(synthetic)} texture crops"
          f" ({time.perf_counter() - t0:.0f} s to load)")
    result = ct.train(config, real, synthetic, val)
    minutes = (time.perf_counter() - t0) / 60.0
    ct.write_onnx(result.model, args.output)
    summary = {"data": [str(d) for d in args.data], "train_crops": len(real),
               "val_crops": len(val), "texture_crops": len(synthetic), "steps": config.steps,
               "batch": config.batch, "seed": config.seed, "threads": config.threads,
               "best_step": result.best_step, "val_cer": result.val_cer,
               "minutes": round(minutes, 1), "onnx_bytes": args.output.stat().st_size}
    print(json.dumps(summary))
    print(f"wrote {args.output} ({summary['onnx_bytes'] / 1e6:.2f} MB) after {minutes:.1f} min")


def cmd_eval(args: argparse.Namespace) -> None:
    from localizer.perception.recognize import RapidOcrRecognizer

    crops = read_held_out_crops(args.data, "test")
    backends: list[tuple[str, object]] = [("crnn", CrnnRecognizer(args.model, num_threads=1))]
    if not args.no_rapidocr:
        backends.append(("rapidocr", RapidOcrRecognizer()))
    print(f"{len(crops.samples)} crops from {args.data} ({crops.n_routes} route dictionaries)")
    unsure = f"conf<{UNSURE_BELOW:g}"
    print(f"{'backend':<10s} {'CER raw':>8s} {'exact raw':>10s} {'CER dict':>9s}"
          f" {'exact dict':>11s} {'rejected':>9s} {'wrong':>6s} {unsure:>9s} {'ms/crop':>8s}")
    for name, backend in backends:
        score = score_recognizer(backend, crops, UNSURE_BELOW)  # type: ignore[arg-type]
        print(f"{name:<10s} {100 * score.cer_raw:7.2f}% {100 * score.exact_raw:9.2f}%"
              f" {100 * score.cer_dict:8.2f}% {100 * score.exact_dict:10.2f}%"
              f" {score.rejected:9d} {score.wrong:6d} {score.unsure:9d}"
              f" {score.ms_per_crop:8.2f}")
        if args.show_errors:
            for read in score.reads:
                if not read.correct_raw:
                    print(f"    {read.path}: {read.truth!r} read {read.read!r} "
                          f"({read.confidence:.2f}) -> {read.corrected!r}")
            print(f"    latency ms/crop: median {score.ms_per_crop_percentile(50):.2f},"
                  f" p95 {score.ms_per_crop_percentile(95):.2f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train", help="train on minesim signs crops and export ONNX")
    p.add_argument("data", type=Path, nargs="+")
    p.add_argument("-o", "--output", type=Path, default=DEFAULT_MODEL_PATH)
    defaults = TrainConfig()
    p.add_argument("--steps", type=int, default=defaults.steps)
    p.add_argument("--batch", type=int, default=defaults.batch)
    p.add_argument("--lr", type=float, default=defaults.lr)
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--threads", type=int, default=defaults.threads)
    p.add_argument("--textures", type=int, default=6000, help="texture crops to render")
    p.add_argument("--eval-every", type=int, default=defaults.eval_every)
    p.set_defaults(func=cmd_train)
    e = sub.add_parser("eval", help="CER, exact match and latency on a held-out set")
    e.add_argument("data", type=Path)
    e.add_argument("--model", type=Path, default=DEFAULT_MODEL_PATH)
    e.add_argument("--no-rapidocr", action="store_true")
    e.add_argument("--show-errors", action="store_true")
    e.set_defaults(func=cmd_eval)
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except DatasetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
