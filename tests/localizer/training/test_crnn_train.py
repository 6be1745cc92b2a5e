"""CRNN training: a tiny run learns and repeats itself exactly; a whole run holds the
validation texts out of training and writes its model; the ONNX export reads as the torch
model does; training crops outside the alphabet are refused."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from localizer.errors import DatasetError
from localizer.perception.crnn import (
    INPUT_HEIGHT,
    INPUT_WIDTH,
    NUM_CLASSES,
    CrnnRecognizer,
    preprocess_crops,
)
from localizer.training.crnn_model import Crnn, CrnnForExport
from localizer.training.crnn_params import TrainConfig
from localizer.training.crnn_train import (
    RANDOM_TEXT_GLYPHS,
    is_validation_text,
    photometric,
    read_training_crops,
    train,
    train_recognizer,
    write_onnx,
)
from minesim.signs.synth.text_crops import texture_pool


@pytest.fixture(scope="module")
def texture_crops() -> list:
    rng = np.random.default_rng(3)
    return texture_pool(rng, 24, lambda text: True, glyphs=RANDOM_TEXT_GLYPHS,
                                   finish=photometric)


def test_tiny_training_run_lowers_the_loss_deterministically(texture_crops: list) -> None:
    config = TrainConfig(steps=30, batch=8, lr=3e-3, seed=5)
    result = train(config, [], texture_crops, [], log=lambda _: None)
    first, last = np.mean(result.losses[:5]), np.mean(result.losses[-5:])
    assert last < 0.8 * first, (first, last)
    short = TrainConfig(steps=3, batch=4, seed=5)
    again = [train(short, [], texture_crops, [], log=lambda _: None) for _ in range(2)]
    assert again[0].losses == again[1].losses
    for a, b in zip(again[0].model.state_dict().values(), again[1].model.state_dict().values(),
                    strict=True):
        assert torch.equal(a, b)


def test_a_whole_run_holds_validation_texts_out_of_the_training_and_texture_crops(
        tmp_path: Path, texture_crops: list) -> None:
    texts = [f"K{k}+050" for k in range(30)]
    val_texts = [t for t in texts if is_validation_text(t)]
    assert 0 < len(val_texts) < len(texts)
    (tmp_path / "set" / "crops").mkdir(parents=True)
    rng = np.random.default_rng(2)
    for k in range(len(texts)):
        cv2.imwrite(str(tmp_path / "set" / "crops" / f"{k}.png"),
                    rng.integers(0, 256, size=(32, 100, 3), dtype=np.uint8))
    (tmp_path / "set" / "rec_train.txt").write_text(
        "".join(f"crops/{k}.png\t{t}\n" for k, t in enumerate(texts)))
    asked: dict[str, object] = {}

    def textures(rng: np.random.Generator, n: int, keep: Callable[[str], bool]) -> list:
        asked["n"], asked["kept"] = n, [t for t in texts if keep(t)]
        return texture_crops[:n]

    lines: list[str] = []
    run = train_recognizer(TrainConfig(steps=2, batch=4, eval_every=1, textures=5),
                           [tmp_path / "set"], textures, tmp_path / "m.onnx", lines.append)
    assert asked == {"n": 5, "kept": [t for t in texts if t not in val_texts]}
    assert (run.train_crops, run.val_crops, run.texture_crops) == (
        len(texts) - len(val_texts), len(val_texts), 5)
    assert lines[0].startswith(f"{run.train_crops} training crops")
    assert [step for step, _ in run.result.val_cer] == [1, 2]
    assert run.summary()["val_cer"] == run.result.val_cer
    assert run.onnx_bytes == (tmp_path / "m.onnx").stat().st_size
    CrnnRecognizer(tmp_path / "m.onnx")  # a usable model


def test_onnx_export_matches_torch(tmp_path: Path) -> None:
    torch.manual_seed(0)
    model = Crnn()
    # A few training-mode passes give the batch-norm layers non-trivial running statistics.
    with torch.no_grad():
        for _ in range(3):
            model(torch.randn(4, 3, INPUT_HEIGHT, INPUT_WIDTH) * 2.0 + 0.5)
    model.eval()
    path = tmp_path / "m.onnx"
    write_onnx(model, path)
    assert not path.with_name("m.onnx.tmp").exists()
    rng = np.random.default_rng(1)
    crops = [rng.integers(0, 256, size=(48, w, 3), dtype=np.uint8) for w in (150, 230, 300)]
    onnx_probs = CrnnRecognizer(path).probabilities(crops)  # batch of 3: not the export's 2
    with torch.no_grad():
        torch_probs = CrnnForExport(model)(torch.from_numpy(preprocess_crops(crops))).numpy()
    assert onnx_probs.shape == (3, INPUT_WIDTH // 4, NUM_CLASSES)
    np.testing.assert_allclose(onnx_probs, torch_probs, atol=1e-4, rtol=0)


def test_training_crops_with_characters_outside_the_alphabet_are_refused(
        tmp_path: Path) -> None:
    (tmp_path / "crops").mkdir()
    cv2.imwrite(str(tmp_path / "crops" / "a.png"), np.zeros((48, 100, 3), np.uint8))
    (tmp_path / "rec_train.txt").write_text("crops/a.png\tK0+050\ncrops/a.png\tk0#050\n")
    with pytest.raises(DatasetError, match=r"rec_train\.txt: crop crops/a\.png: text 'k0#050'"):
        read_training_crops(tmp_path)
    (tmp_path / "rec_train.txt").write_text("crops/a.png\tK0+050\n")
    assert [s.text for s in read_training_crops(tmp_path)] == ["K0+050"]


def test_a_config_refuses_nonsense() -> None:
    with pytest.raises(ValueError, match="steps"):
        TrainConfig(steps=0)
    with pytest.raises(ValueError, match="real_share"):
        TrainConfig(real_share=1.5)
