"""The DROW network (seed paper, public v1 code): a small 1-D CNN over one window per beam.

Valid (unpadded) convolutions take a 48-sample window down to one output vector:
48 -5-> 44 -5-> 40 -pool-> 20 -5-> 16 -3-> 14 -pool-> 7 -5-> 3 -3-> 1.
Each hidden convolution is followed by batch-norm, ReLU and dropout; the output convolution
gives ``1 + n_classes`` class logits (background first) and the offsets (dx, dy) in metres (one
pair, or with `offset_sets` = n_classes one pair per class, class-major), and starts at zero
(weights and bias), so an untrained net predicts uniform classes and no offset.
"""

from __future__ import annotations

import torch
from torch import nn

from drow_detect.config import DetectorConfig


class FastDropout(nn.Module):
    """Element-wise dropout with the same distribution as `nn.Dropout`, faster on CPU.

    `nn.Dropout` draws its mask with `bernoulli_`, which took 38 % of a training step on the
    development CPU; comparing `rand_like` against p gives the same Bernoulli(1 - p) mask (kept
    values scaled by 1 / (1 - p)) in about a third of the time (a whole training step: 1.3x,
    `benchmarks/training.py`). Identity in eval mode, as nn.Dropout.
    """

    def __init__(self, p: float = 0.5) -> None:
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout probability must be in [0, 1), got {p}")
        self.p = p

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        with torch.no_grad():
            mask = (torch.rand_like(x) >= self.p).to(x.dtype).mul_(1.0 / (1.0 - self.p))
        return x * mask

    def extra_repr(self) -> str:
        return f"p={self.p}"


HIDDEN: tuple[tuple[int, int], ...] = ((64, 5), (64, 5), (128, 5), (128, 3), (256, 5))
"""(channels, kernel) of the hidden convolutions; max-pool 2 after the 2nd and the 4th."""
POOL_AFTER: frozenset[int] = frozenset({1, 3})
OUT_KERNEL = 3


def output_length(n_samples: int) -> int:
    """Length of the network's output for windows of `n_samples` (1 for the paper's 48)."""
    length = n_samples
    for i, (_, k) in enumerate(HIDDEN):
        length -= k - 1
        if i in POOL_AFTER:
            length //= 2
    return length - (OUT_KERNEL - 1)


class DrowNet(nn.Module):
    """Windows (B, C, n) -> (B, 1 + n_classes + 2 offset_sets): class logits then (dx, dy).

    C = `in_channels`: 1 for the paper's single-scan windows (which may also be given as (B, n)),
    T for temporal inputs (the current scan's window first, `drow_detect.temporal`).
    """

    def __init__(self, n_classes: int, n_samples: int = 48, dropout: float = 0.25,
                 batch_norm_eps: float = 1e-5, in_channels: int = 1, offset_sets: int = 1
                 ) -> None:
        super().__init__()
        if n_classes < 1:
            raise ValueError(f"DrowNet needs at least one class, got {n_classes}")
        check_offset_sets(offset_sets, n_classes)
        if output_length(n_samples) != 1:
            raise ValueError(f"DrowNet's valid convolutions need windows of 48 or 49 samples "
                             f"(one output per window), got n = {n_samples}")
        if in_channels < 1:
            raise ValueError(f"DrowNet needs at least one input channel, got {in_channels}")
        self.n_classes = n_classes
        self.n_samples = n_samples
        self.in_channels = in_channels
        self.offset_sets = offset_sets
        layers: list[nn.Module] = []
        c_in = in_channels
        for i, (c_out, k) in enumerate(HIDDEN):
            layers += [nn.Conv1d(c_in, c_out, k, bias=False),
                       nn.BatchNorm1d(c_out, eps=batch_norm_eps),
                       nn.ReLU(inplace=True),
                       FastDropout(dropout)]
            if i in POOL_AFTER:
                layers.append(nn.MaxPool1d(2))
            c_in = c_out
        self.features = nn.Sequential(*layers)
        self.head = nn.Conv1d(c_in, 1 + n_classes + 2 * offset_sets, OUT_KERNEL)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    @classmethod
    def from_config(cls, config: DetectorConfig) -> "DrowNet":
        return cls(len(config.classes), config.cutout.n_samples, config.network.dropout,
                   config.network.batch_norm_eps, config.temporal.scans, config.offset_sets)

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        if windows.dim() == 2:
            windows = windows.unsqueeze(1)
        return self.head(self.features(windows)).squeeze(-1)


def check_offset_sets(offset_sets: int, n_classes: int) -> None:
    if offset_sets not in (1, n_classes):
        raise ValueError(f"offset sets must be 1 (shared) or the number of classes "
                         f"({n_classes}), got {offset_sets}")


def split_outputs(out: torch.Tensor, n_classes: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(class logits (B, 1 + n_classes), offsets (B, 2), or (B, n_classes, 2) with per-class
    offsets) from the network output."""
    logits, off = out[:, : 1 + n_classes], out[:, 1 + n_classes:]
    if off.shape[1] == 2:
        return logits, off
    return logits, off.reshape(off.shape[0], -1, 2)


def own_class_offsets(pred: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Offsets (B, 2) of each window's labelled class from (B, 2) or per-class (B, C, 2)
    predictions (background windows get the first class's; their offsets are never used)."""
    if pred.dim() == 2:
        return pred
    k = (labels - 1).clamp(min=0)
    return pred[torch.arange(pred.shape[0], device=pred.device), k]


class DrowMLP(nn.Module):
    """Ablation: fully connected layers over the same windows, same outputs as `DrowNet`.

    Hidden layers are Linear -> batch-norm -> ReLU -> dropout; the output layer starts at zero.
    """

    def __init__(self, n_classes: int, n_samples: int = 48, hidden: tuple[int, ...] = (256, 256),
                 dropout: float = 0.25, batch_norm_eps: float = 1e-5, in_channels: int = 1,
                 offset_sets: int = 1) -> None:
        super().__init__()
        if n_classes < 1:
            raise ValueError(f"DrowMLP needs at least one class, got {n_classes}")
        check_offset_sets(offset_sets, n_classes)
        self.offset_sets = offset_sets
        self.n_classes = n_classes
        self.n_samples = n_samples
        self.in_channels = in_channels
        layers: list[nn.Module] = []
        width = n_samples * in_channels
        for h in hidden:
            layers += [nn.Linear(width, h, bias=False), nn.BatchNorm1d(h, eps=batch_norm_eps),
                       nn.ReLU(inplace=True), FastDropout(dropout)]
            width = h
        self.features = nn.Sequential(*layers)
        self.head = nn.Linear(width, 1 + n_classes + 2 * offset_sets)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(windows.reshape(windows.shape[0], -1)))


def build_network(config: DetectorConfig) -> nn.Module:
    """The network `config.network.architecture` names, sized for its classes and windows."""
    net = config.network
    if net.architecture == "mlp":
        return DrowMLP(len(config.classes), config.cutout.n_samples, net.mlp_hidden,
                       net.dropout, net.batch_norm_eps, config.temporal.scans, config.offset_sets)
    return DrowNet.from_config(config)
