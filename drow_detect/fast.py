"""Fast CPU inference of a trained `DrowNet`: same outputs as eval-mode eager, within float tolerance.

Batch-norm is folded into the preceding (bias-free) convolution, ``W' = W * g / sqrt(v + eps)``,
``b' = beta - m * g / sqrt(v + eps)``; dropout vanishes in inference. Three implementations, the
first that works (and agrees with the folded reference on a probe batch) is used:

1. `FusedDrowNet`: channels-last (NHWC) all the way. The first layer (one input channel, where
   oneDNN's convolution reaches ~4 GFLOP/s and costs a third of the whole net) is an explicit
   5-tap im2col GEMM (with several input channels, a oneDNN convolution like the rest); the
   four big convolutions are oneDNN convolutions with prepacked weights
   and the ReLU fused in (``torch.ops.mkldnn._convolution_pointwise``, the kernel torch's own
   compiler emits on CPU); max-pools are an elementwise maximum of even and odd positions; the
   output layer is a GEMM over the flattened last feature map.
2. The folded net as 1xk 2-D convolutions, traced, frozen and optimised for inference.
3. The folded eager net.

`precision="bfloat16"` runs `FusedDrowNet`'s four big convolutions in bfloat16 (float32
accumulation; the first layer and the output GEMM stay float32): on CPUs with AMX tiles
(Intel Sapphire Rapids and later) about three times faster, logits within ~1 % of float32.
"auto" picks it only where AMX is present (`bf16_is_native`); elsewhere bfloat16 would be
emulated and slower, so float32 is kept.
"""

from __future__ import annotations

import warnings
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

from drow_detect.network import DrowNet, POOL_AFTER


def fold_batch_norm(net: DrowNet) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(weight (C_out, C_in, k), bias (C_out,)) of every convolution with its BN folded in."""
    layers = list(net.features)
    folded: list[tuple[torch.Tensor, torch.Tensor]] = []
    for i, m in enumerate(layers):
        if isinstance(m, nn.Conv1d):
            bn = layers[i + 1]
            if not isinstance(bn, nn.BatchNorm1d):
                raise TypeError("every hidden convolution of DrowNet must be followed by BatchNorm1d")
            scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            w = m.weight * scale[:, None, None]
            b = bn.bias - bn.running_mean * scale
            if m.bias is not None:
                b = b + m.bias * scale
            folded.append((w.detach().clone(), b.detach().clone()))
    head_b = net.head.bias if net.head.bias is not None else torch.zeros(net.head.out_channels)
    folded.append((net.head.weight.detach().clone(), head_b.detach().clone()))
    return folded


class FoldedDrowNet(nn.Module):
    """The inference-only DrowNet: folded 1xk convolutions, ReLU, max-pools; (B, C, n) -> (B, out)."""

    def __init__(self, net: DrowNet) -> None:
        super().__init__()
        self.convs = nn.ModuleList()
        for w, b in fold_batch_norm(net):
            conv = nn.Conv2d(w.shape[1], w.shape[0], (1, w.shape[2]))
            with torch.no_grad():
                conv.weight.copy_(w[:, :, None, :])
                conv.bias.copy_(b)
            self.convs.append(conv)
        self.n_hidden = len(self.convs) - 1
        self.in_channels = net.in_channels

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        h = windows.reshape(windows.shape[0], self.in_channels, 1, windows.shape[-1])
        for i in range(self.n_hidden):
            h = F.relu(self.convs[i](h))
            if i in POOL_AFTER:
                h = F.max_pool2d(h, (1, 2))
        return self.convs[self.n_hidden](h).flatten(1)


class FusedDrowNet(nn.Module):
    """Folded DrowNet in NHWC with oneDNN conv+ReLU kernels; (B, C, n) (or (B, n) for C = 1) ->
    (B, out)."""

    def __init__(self, net: DrowNet, plan_batch: int = 450,
                 dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        layers = fold_batch_norm(net)
        self.dtype = dtype  # of the hidden convolutions (weights, activations)
        self.n_samples = net.n_samples
        w0, b0 = layers[0]                                   # (64, C, 5)
        self.k0 = w0.shape[2]
        self.c0 = w0.shape[0]
        self.in_channels = w0.shape[1]
        self.taps = self.in_channels * self.k0
        conv = torch.ops.mkldnn._convolution_pointwise
        reorder = torch.ops.mkldnn._reorder_convolution_weight
        self._conv = conv
        # One input channel: (k0 + 1, 64), the taps then the bias (met by a column of ones in
        # the im2col matrix). Several (a temporal model): oneDNN's convolution beats the im2col
        # GEMM (0.23 against 0.7 ms for 450 five-channel windows), so layer 0 is one too.
        self.w0: torch.Tensor | None = None
        self.first: tuple[torch.Tensor, torch.Tensor] | None = None
        if self.in_channels == 1:
            self.w0 = torch.cat([w0.reshape(self.c0, self.taps).t(), b0[None, :]]).contiguous()
        else:
            self.first = (reorder(w0[:, :, None, :].contiguous().to(dtype), [0, 0], [1, 1],
                                  [1, 1], 1, [plan_batch, self.in_channels, 1, self.n_samples]),
                          b0.contiguous().to(dtype))
        self.hidden: list[tuple[torch.Tensor, torch.Tensor, bool]] = []
        length = self.n_samples - self.k0 + 1
        for i, (w, b) in enumerate(layers[1:-1], start=1):
            w4 = w[:, :, None, :].contiguous().to(dtype)
            packed = reorder(w4, [0, 0], [1, 1], [1, 1], 1, [plan_batch, w.shape[1], 1, length])
            self.hidden.append((packed, b.contiguous().to(dtype), i in POOL_AFTER))
            length = length - w.shape[2] + 1
            if i in POOL_AFTER:
                length //= 2
        wh, bh = layers[-1]                                  # (out, 256, 3)
        self.head_len = wh.shape[2]
        if length != self.head_len:
            raise ValueError(f"feature map length {length} != output kernel {self.head_len}")
        # row index k * C + c matches the NHWC flattening of the last feature map
        self.wh = wh.permute(2, 1, 0).reshape(-1, wh.shape[0]).contiguous()
        self.bh = bh.contiguous()

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        b = windows.shape[0]
        x = windows.reshape(b, self.in_channels, self.n_samples)
        lo = self.n_samples - self.k0 + 1
        if self.first is None:
            cols = torch.ones(b, lo, self.taps + 1)
            cols[:, :, : self.taps] = x[:, 0].unfold(1, self.k0, 1)      # (B, L, k0) taps
            h = torch.mm(cols.view(b * lo, self.taps + 1), self.w0).relu_()  # (B * L, C) = NHWC
            h = h.to(self.dtype)
            layers = self.hidden
        else:                                     # (B, C, n) -> NHWC (B, 1, n, C) as NCHW view
            h = x.permute(0, 2, 1).contiguous().to(self.dtype)
            layers = [(*self.first, False), *self.hidden]
        length, chans = (lo, self.c0) if self.first is None else (self.n_samples, self.in_channels)
        for w, bias, pool in layers:
            nchw = h.view(b, 1, length, chans).permute(0, 3, 1, 2)      # channels-last view
            out = self._conv(nchw, w, bias, [0, 0], [1, 1], [1, 1], 1, "relu", [], "")
            chans, length = out.shape[1], out.shape[3]
            h = out.permute(0, 2, 3, 1).reshape(b, length, chans)       # NHWC, no copy
            if pool:
                length //= 2
                h = torch.maximum(h[:, 0:2 * length:2], h[:, 1:2 * length:2])
        return torch.addmm(self.bh, h.reshape(b, length * chans).float(), self.wh)


Precision = Literal["float32", "bfloat16", "auto"]
BF16_TOLERANCE = 0.03
"""Largest logit difference of the bfloat16 net against float32, relative to the largest
logit (at least 1), accepted on the probe batch (measured on the shipped model: 0.3 %)."""


def bf16_is_native() -> bool:
    """Whether this CPU multiplies bfloat16 matrices in hardware (AMX tiles), where the
    bfloat16 network is faster than float32."""
    probe = getattr(torch.cpu, "_is_amx_tile_supported", None)
    try:
        return bool(probe()) if probe is not None else False
    except RuntimeError:  # pragma: no cover - torch build without the query
        return False


def resolve_precision(precision: Precision) -> Literal["float32", "bfloat16"]:
    """`precision` with "auto" decided for this machine."""
    if precision == "auto":
        return "bfloat16" if bf16_is_native() else "float32"
    return precision


def _agrees(candidate: nn.Module, reference: nn.Module, n_samples: int, in_channels: int = 1,
            rel_tol: float = 1e-4) -> bool:
    """Whether `candidate` runs and matches `reference` on a random probe batch."""
    gen = torch.Generator().manual_seed(0)
    probe = torch.rand(13, in_channels, n_samples, generator=gen) * 2 - 1
    with torch.inference_mode():
        want = reference(probe)
        got = candidate(probe)
    tol = rel_tol * max(1.0, float(want.abs().max()))
    return got.shape == want.shape and bool(torch.allclose(got, want, atol=tol, rtol=rel_tol))


def fast_network(net: DrowNet, example_batch: int = 64, prefer: str = "fused",
                 precision: Precision = "float32") -> nn.Module:
    """The fastest implementation of `net` that agrees with the folded reference on this machine.

    `prefer`: "fused" (try `FusedDrowNet` first), "traced" (skip it) or "folded" (eager only).
    `precision` (see the module doc): "bfloat16" (or "auto" on an AMX CPU) returns the
    bfloat16 `FusedDrowNet` where it runs and agrees within `BF16_TOLERANCE`, else warns and
    falls back to float32 (`network_precision` says which one runs).
    """
    folded = FoldedDrowNet(net.cpu()).eval()
    return _fast_network(net, folded, example_batch, prefer, resolve_precision(precision))


def network_precision(module: nn.Module) -> str:
    """"bfloat16" for the bfloat16 `FusedDrowNet`, else "float32"."""
    return "bfloat16" if getattr(module, "dtype", None) == torch.bfloat16 else "float32"


def _fast_network(net: DrowNet, folded: nn.Module, example_batch: int, prefer: str,
                  precision: str) -> nn.Module:
    if precision == "bfloat16":
        try:
            bf16 = FusedDrowNet(net, dtype=torch.bfloat16).eval()
            if _agrees(bf16, folded, net.n_samples, net.in_channels, BF16_TOLERANCE):
                return bf16
            warnings.warn("the bfloat16 DROW net disagrees with float32 beyond "
                          f"{BF16_TOLERANCE:g}; running float32", RuntimeWarning, stacklevel=3)
        except (RuntimeError, AttributeError, ValueError) as exc:  # no bf16 oneDNN kernels
            warnings.warn(f"bfloat16 inference is not available here ({exc}); running float32",
                          RuntimeWarning, stacklevel=3)
    if prefer == "folded":
        return folded
    if prefer == "fused":
        try:
            fused = FusedDrowNet(net).eval()
            if _agrees(fused, folded, net.n_samples, net.in_channels):
                return fused
        except (RuntimeError, AttributeError, ValueError):  # op missing in this torch build
            pass
    return traced_network(net, folded, example_batch)


def traced_network(net: DrowNet, folded: nn.Module, example_batch: int = 64) -> nn.Module:
    """`net` folded, traced, frozen and optimised for CPU inference (any batch size).

    TorchScript is deprecated in recent torch; should tracing fail, the folded eager module is
    returned (same results, somewhat slower).
    """
    example = torch.zeros(example_batch, net.in_channels, net.n_samples)
    with torch.inference_mode(False), torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            traced = torch.jit.optimize_for_inference(torch.jit.trace(folded, example))
            if _agrees(traced, folded, net.n_samples, net.in_channels):
                return traced
            warnings.warn("the traced DROW net disagrees with the eager one; using the eager net",
                          RuntimeWarning, stacklevel=2)
            return folded
        except (RuntimeError, AttributeError) as exc:  # pragma: no cover - torch-version dependent
            warnings.warn(f"TorchScript optimisation failed ({exc}); using the folded eager net",
                          RuntimeWarning, stacklevel=2)
            return folded
