"""The CRNN sign-text recognizer in PyTorch (training only; inference runs the ONNX export).

Seed section 2.3.1: MobileNetV3 features, bidirectional GRU context, CTC head. Here:

* a MobileNetV3-style extractor (inverted residual blocks: 1x1 expand, depthwise 3x3,
  squeeze-excite, 1x1 project; hard-swish in the deeper half) with *rectangular* strides:
  height 32 -> 1 (stride 2 five times) but width only /4, so a 160-column crop gives 40
  time steps, several per character;
* a 2-layer bidirectional GRU over those steps;
* a linear layer to the CTC classes (blank + ``localizer.perception.crnn.ALPHABET``).

``CrnnForExport`` appends the softmax, so the ONNX model outputs (N, T, C) probabilities
that :func:`localizer.perception.crnn.ctc_greedy_decode` takes directly.
"""

from __future__ import annotations

import torch
from torch import nn

from localizer.perception.crnn import INPUT_HEIGHT, NUM_CLASSES


class SqueezeExcite(nn.Module):
    def __init__(self, channels: int, reduction: int = 4) -> None:
        super().__init__()
        hidden = max(8, channels // reduction)
        self.gate = nn.Sequential(
            nn.AdaptiveAvgPool2d(1),
            nn.Conv2d(channels, hidden, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(hidden, channels, 1),
            nn.Hardsigmoid(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gate(x)


class InvertedResidual(nn.Module):
    """MobileNetV3 block: expand 1x1, depthwise 3x3 (stride ``stride``), SE, project 1x1."""

    def __init__(self, c_in: int, c_expand: int, c_out: int, stride: tuple[int, int],
                 use_se: bool, use_hswish: bool) -> None:
        super().__init__()
        act = nn.Hardswish if use_hswish else nn.ReLU
        layers: list[nn.Module] = []
        if c_expand != c_in:
            layers += [nn.Conv2d(c_in, c_expand, 1, bias=False), nn.BatchNorm2d(c_expand), act()]
        layers += [
            nn.Conv2d(c_expand, c_expand, 3, stride=stride, padding=1, groups=c_expand,
                      bias=False),
            nn.BatchNorm2d(c_expand),
            act(),
        ]
        if use_se:
            layers.append(SqueezeExcite(c_expand))
        layers += [nn.Conv2d(c_expand, c_out, 1, bias=False), nn.BatchNorm2d(c_out)]
        self.block = nn.Sequential(*layers)
        self.residual = stride == (1, 1) and c_in == c_out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.block(x)
        return x + y if self.residual else y


# (expand, out, stride (h, w), SE, hard-swish) after a 3x3 stride-2 stem of 16 channels.
# Height 32 -> 16 (stem) -> 8 -> 4 -> 2 -> 1; width 160 -> 80 (stem) -> 40.
_BLOCKS: tuple[tuple[int, int, tuple[int, int], bool, bool], ...] = (
    (16, 16, (2, 2), True, False),
    (64, 24, (2, 1), False, False),
    (96, 40, (2, 1), True, True),
    (120, 48, (1, 1), True, True),
    (144, 64, (2, 1), True, True),
)


class Crnn(nn.Module):
    """(N, 3, 32, W) standardized crops -> (N, W / 4, NUM_CLASSES) CTC logits."""

    def __init__(self, hidden: int = 48, num_classes: int = NUM_CLASSES) -> None:
        super().__init__()
        stem = 16
        layers: list[nn.Module] = [
            nn.Conv2d(3, stem, 3, stride=2, padding=1, bias=False),
            nn.BatchNorm2d(stem),
            nn.Hardswish(),
        ]
        c = stem
        for expand, out, stride, se, hs in _BLOCKS:
            layers.append(InvertedResidual(c, expand, out, stride, se, hs))
            c = out
        layers += [nn.Conv2d(c, 96, 1, bias=False), nn.BatchNorm2d(96), nn.Hardswish()]
        self.features = nn.Sequential(*layers)
        self.rnn = nn.GRU(96, hidden, num_layers=2, bidirectional=True, batch_first=True)
        self.head = nn.Linear(2 * hidden, num_classes)
        if INPUT_HEIGHT != 32:  # the strides above bring exactly 32 rows to 1
            raise ValueError(f"this network needs INPUT_HEIGHT 32, got {INPUT_HEIGHT}")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.features(x)  # (N, C, 1, T)
        f = f.squeeze(2).permute(0, 2, 1)  # (N, T, C)
        f, _ = self.rnn(f)
        return self.head(f)


class CrnnForExport(nn.Module):
    """The trained CRNN with a softmax: the (N, T, C) probabilities the ONNX model outputs."""

    def __init__(self, model: Crnn) -> None:
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.model(x), dim=-1)


def export_onnx(model: Crnn, path: str, batch: int = 2) -> None:
    """Write ``model`` (eval mode) with a softmax to ONNX at ``path``, batch axis dynamic."""
    from localizer.perception.crnn import INPUT_WIDTH

    wrapper = CrnnForExport(model).eval()
    dummy = torch.zeros(batch, 3, INPUT_HEIGHT, INPUT_WIDTH)
    torch.onnx.export(
        wrapper, (dummy,), path, input_names=["image"], output_names=["probs"],
        dynamic_axes={"image": {0: "batch"}, "probs": {0: "batch"}}, opset_version=17,
        dynamo=False,
    )
