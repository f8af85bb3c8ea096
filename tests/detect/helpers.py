"""Helpers of the detector tests: a randomly initialised DrowNet with non-trivial BN."""

from __future__ import annotations

import torch

from drow_detect.network import DrowNet


def random_net(n_classes: int = 3, seed: int = 0, offset_sets: int = 1,
               in_channels: int = 1) -> DrowNet:
    """A DrowNet in eval mode with random weights, non-zero head and random BN statistics, all
    drawn from `seed` (the same network in every process)."""
    gen = torch.Generator().manual_seed(seed)
    net = DrowNet(n_classes, offset_sets=offset_sets, in_channels=in_channels)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.Conv1d) and m is not net.head:  # He-style init, seeded
                fan_in = m.weight.shape[1] * m.weight.shape[2]
                m.weight.copy_(torch.randn(m.weight.shape, generator=gen) * (2.0 / fan_in) ** 0.5)
            if isinstance(m, torch.nn.BatchNorm1d):
                n = m.num_features
                m.running_mean.copy_(torch.rand(n, generator=gen) * 2 - 1)
                m.running_var.copy_(torch.rand(n, generator=gen) * 1.5 + 0.5)
                m.weight.copy_(torch.rand(n, generator=gen) + 0.5)
                m.bias.copy_(torch.rand(n, generator=gen) - 0.5)
        net.head.weight.copy_(torch.randn(net.head.weight.shape, generator=gen) * 0.05)
        net.head.bias.copy_(torch.randn(net.head.bias.shape, generator=gen) * 0.1)
    return net.eval()


