"""Parameters of a CRNN training run (no torch: tools read their defaults from here)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class TrainConfig:
    """One training run of :func:`localizer.training.crnn_train.train` (``textures``:
    of :func:`~localizer.training.crnn_train.train_recognizer`)."""

    steps: int = 3000
    batch: int = 32
    lr: float = 3e-3  # peak of the warm-up + cosine schedule
    seed: int = 0
    threads: int = 1  # torch intra-op threads (part of what makes a run repeatable)
    real_share: float = 0.35  # share of each batch drawn from the real crops
    eval_every: int = 250  # validation every this many steps (and at the last)
    textures: int = 6000  # synthetic crops train_recognizer renders and mixes in

    def __post_init__(self) -> None:
        for name in ("steps", "batch", "threads", "eval_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.textures < 0:
            raise ValueError(f"textures must be >= 0, got {self.textures}")
        if not self.lr > 0.0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if not 0.0 <= self.real_share <= 1.0:
            raise ValueError(f"real_share must be in [0, 1], got {self.real_share}")
