"""Generate a synthetic sign-image set and print where the time goes (a benchmark too).

    .venv/bin/python tools/make_sign_dataset.py OUT [--n 1000] [--seed 0]
        [--split both|train|test] [--force]

Writes the same output as ``minesim signs`` (:func:`minesim.signs.synth.generate.
generate_sign_dataset`) and prints frames/s overall, seconds per stage (routes and worlds
once per route; sample, render, labels, augment, write per frame, with ms per frame) and
the counts per split. A progress bar goes to stderr.

Exit status 0, or 1 with one ``error:`` line (e.g. OUT exists without ``--force``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from minesim.errors import MinesimError
from minesim.signs.synth.generate import generate_sign_dataset


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--split", choices=("both", "train", "test"), default="both")
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)

    try:
        with tqdm(total=args.n, unit=" frames", delay=1.0) as bar:  # none for an early error
            summary = generate_sign_dataset(
                args.out, args.n, seed=args.seed, split=args.split, force=args.force,
                on_frame=lambda: bar.update(1),
            )
    except MinesimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"{summary.n_frames} frames in {summary.seconds:.1f} s: "
          f"{summary.frames_per_s:.1f} frames/s ({1000 / summary.frames_per_s:.0f} ms/frame)")
    per_frame = {"sample", "render", "labels", "augment", "write"}
    for name, seconds in summary.stage_seconds.items():
        extra = f"  {1000 * seconds / summary.n_frames:6.1f} ms/frame" if name in per_frame else ""
        print(f"  {name:<8s} {seconds:7.2f} s{extra}")
    for split, counts in summary.counts.items():
        print(f"  {split}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
