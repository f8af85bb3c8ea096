"""Median seconds per DROW training step (1024 windows, forward + backward + optimiser step).

python benchmarks/training.py [--json] [--repeats R] [--threads N]. Compares the network as it
trains (`FastDropout`) with the same network using `torch.nn.Dropout`, interleaved in one run so
that the machine's load hits both alike, and says what share of a step dropout costs.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from drow_detect.network import DrowNet, FastDropout
from drow_detect.training import drow_loss


def with_nn_dropout(net: DrowNet) -> DrowNet:
    """The same network with every FastDropout replaced by torch.nn.Dropout (the baseline)."""
    for i, m in enumerate(net.features):
        if isinstance(m, FastDropout):
            net.features[i] = torch.nn.Dropout(m.p)
    return net


def step_fn(net: DrowNet, batch: int, seed: int):
    """One AdaDelta step with the training loss (`drow_loss`) on a fixed random batch."""
    gen = torch.Generator().manual_seed(seed)
    x = torch.randn(batch, 1, 48, generator=gen)
    y = torch.randint(0, 1 + net.n_classes, (batch,), generator=gen)
    offsets = 0.3 * torch.randn(batch, 2, generator=gen)
    opt = torch.optim.Adadelta(net.parameters(), lr=1.0, rho=0.95, eps=1e-7)
    net.train()

    def step() -> None:
        loss, _, _ = drow_loss(net(x), y, offsets, net.n_classes)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    return step


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--repeats", type=int, default=30, help="timed steps per variant")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    p.add_argument("--batch", type=int, default=1024)
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    fast = DrowNet(3)
    base = with_nn_dropout(DrowNet(3))
    base.load_state_dict(fast.state_dict())
    steps = {"FastDropout": step_fn(fast, args.batch, 1), "nn.Dropout": step_fn(base, args.batch, 1)}
    for s in steps.values():  # warm-up
        for _ in range(3):
            s()
    times: dict[str, list[float]] = {k: [] for k in steps}
    for _ in range(args.repeats):  # interleaved
        for k, s in steps.items():
            t0 = time.perf_counter()
            s()
            times[k].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in times.items()}
    res = {"fast_dropout_s": med["FastDropout"], "nn_dropout_s": med["nn.Dropout"],
           "ratio": med["nn.Dropout"] / med["FastDropout"], "threads": torch.get_num_threads(),
           "batch": args.batch, "repeats": args.repeats}
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"training step, {args.batch} windows, {res['threads']} threads, median of {args.repeats}:")
    print(f"{'variant':>12} | {'s / step':>8} | {'batches / s':>11}")
    for k, v in med.items():
        print(f"{k:>12} | {v:8.3f} | {1 / v:11.1f}")
    print(f"nn.Dropout / FastDropout = {res['ratio']:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
