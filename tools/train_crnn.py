"""Train the CRNN sign-text recognizer on ``minesim signs`` crops; export it to ONNX.

    .venv/bin/python tools/train_crnn.py train DATA [DATA ...] [--steps 3000] [--seed 0]
        [--textures 6000] [-o localizer/assets/models/crnn_signs.onnx]
    .venv/bin/python tools/train_crnn.py eval DIR [--model PATH] [--no-rapidocr]
        [--show-errors]

``train``: :func:`localizer.training.crnn_train.train_recognizer` on the DATA folders
(``minesim signs --split train`` outputs or ``tools/make_detector_crops.py`` ones), mixed
with ``--textures`` plate-texture crops of :mod:`minesim.signs.synth.text_crops` whose
texts are of the generator's train split, finished with the trainer's photometric
degradation. Prints the data's counts, a line per validation, the run as one JSON line
(``RecognizerTraining.summary``) and the model written.

``eval``: :func:`localizer.training.crnn_eval.evaluate_recognizers` on DIR's
``rec_test.txt`` crops; prints a row per backend: corpus CER and exact match, raw and after
the route's dictionary, rejected and wrong reads, unsure reads, mean latency per crop.
``--show-errors`` adds every wrong raw read and the latency's median and p95.

Exit status 0, or 1 with one ``error:`` line for a malformed or missing set.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from localizer.errors import DatasetError
from localizer.perception.crnn import DEFAULT_MODEL_PATH
from localizer.training.crnn_eval import evaluate_recognizers
from localizer.training.crnn_params import TrainConfig


def cmd_train(args: argparse.Namespace, config: TrainConfig) -> None:
    # torch only for training: ``eval`` runs without it
    from localizer.training import crnn_train as ct
    from minesim.signs.synth.text_crops import texture_pool, train_text_filter

    keep_train = train_text_filter()

    def textures(rng: np.random.Generator, n: int,
                 keep: Callable[[str], bool]) -> list[ct.TextSample]:
        return texture_pool(rng, n, lambda t: keep_train(t) and keep(t),
                            glyphs=ct.RANDOM_TEXT_GLYPHS, finish=ct.photometric)

    run = ct.train_recognizer(config, args.data, textures, args.output)
    print(json.dumps(run.summary()))
    print(f"wrote {run.output} ({run.onnx_bytes / 1e6:.2f} MB) after {run.seconds / 60:.1f} min")


def cmd_eval(args: argparse.Namespace) -> None:
    evaluation = evaluate_recognizers(args.data, "test", args.model,
                                      rapidocr=not args.no_rapidocr)
    crops = evaluation.crops
    print(f"{len(crops.samples)} crops from {args.data} ({crops.n_routes} route dictionaries)")
    unsure = f"conf<{evaluation.params.unsure_below:g}"
    print(f"{'backend':<10s} {'CER raw':>8s} {'exact raw':>10s} {'CER dict':>9s}"
          f" {'exact dict':>11s} {'rejected':>9s} {'wrong':>6s} {unsure:>9s} {'ms/crop':>8s}")
    for name, score in evaluation.scores.items():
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
    p.add_argument("--textures", type=int, default=defaults.textures,
                   help="texture crops to render")
    p.add_argument("--eval-every", type=int, default=defaults.eval_every)
    e = sub.add_parser("eval", help="CER, exact match and latency on a held-out set")
    e.add_argument("data", type=Path)
    e.add_argument("--model", type=Path, default=DEFAULT_MODEL_PATH)
    e.add_argument("--no-rapidocr", action="store_true")
    e.add_argument("--show-errors", action="store_true")
    args = parser.parse_args(argv)
    try:
        if args.command == "train":
            try:
                config = TrainConfig(steps=args.steps, batch=args.batch, lr=args.lr,
                                     seed=args.seed, threads=args.threads,
                                     eval_every=args.eval_every, textures=args.textures)
            except ValueError as err:
                parser.error(str(err))
            cmd_train(args, config)
        else:
            cmd_eval(args)
    except DatasetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
