"""Per-scan time of the DROW detector's stages at 450 beams, beside a plain eager-PyTorch baseline.

A synthetic S300 scan (a room's walls, a few leg-sized discs and a wheelchair-sized block) goes
through a randomly initialised network (random batch-norm statistics) whose voting threshold T is
set so that about `--vote-fraction` of the windows vote, so the voting does realistic work. All
timings are medians over `--repeats` rounds; the stages and the baseline are interleaved in every
round so that load from other processes hits them alike.

With ``--scans T`` (T > 1) the network is a temporal one (T input channels) and the cutout stage
includes re-projecting the T - 1 past scans (a robot driving at 1 m/s) into the current frame.

With ``--idle-ms D`` each round also times one more ``detect(scan)`` after the baselines: in
every other round after sleeping D ms first, as a laser's scan arrives after the node idled
since the last (13 Hz: about 70 ms), and in the rounds between without the sleep (the control:
same call, same predecessors). On these shared cores caches go cold while idling, and the call
after the sleep is much slower.

    python benchmarks/detector.py [--repeats 200] [--threads 2] [--scans 1] [--per-class-offsets]
                                  [--idle-ms 0] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from drow_detect.config import DetectorConfig, InferenceConfig, NetworkConfig, TemporalConfig  # noqa: E402
from drow_detect.detector import Detector  # noqa: E402
from drow_detect.fast import fast_network  # noqa: E402
from drow_detect.network import DrowNet  # noqa: E402
from drow_detect.scan import Scan  # noqa: E402
from drow_detect.targets import offsets_to_xy  # noqa: E402
from drow_detect.temporal import ScanHistory  # noqa: E402
from drow_detect.voting import vote, vote_weight  # noqa: E402

FLOP_PER_WINDOW = 2 * 2.672e6


def synthetic_scan(seed: int = 0, beams: int = 450) -> Scan:
    """Walls of a 9 x 7 m room, four legs (two people) and a 0.6 m wheelchair, 1 cm noise.

    450 beams: the DROW S300 geometry; any other count spreads the beams over 270 deg (768: the
    0.35 deg Hokuyo of the real Leigh recordings)."""
    rng = np.random.default_rng(seed)
    scan = (Scan.drow(np.zeros(450)) if beams == 450 else
            Scan(np.zeros(beams), -0.75 * math.pi, 1.5 * math.pi / (beams - 1)))
    ang = scan.angles
    c, s = np.cos(ang), np.sin(ang)
    with np.errstate(divide="ignore"):
        walls = np.stack([np.where(c > 0, 6.0 / c, np.inf), np.where(c < 0, -3.0 / c, np.inf),
                          np.where(s > 0, 3.5 / s, np.inf), np.where(s < 0, -3.5 / s, np.inf)])
    r = walls.min(axis=0)
    discs = [(2.0, 0.9, 0.07), (2.1, 1.2, 0.07), (3.5, -1.2, 0.08), (3.6, -0.9, 0.08),
             (1.5, -2.0, 0.3)]
    for x, y, rad in discs:
        d = math.hypot(x, y)
        off = ang - math.atan2(y, x)
        across = d * np.sin(off)
        hit = (np.abs(across) < rad) & (np.cos(off) > 0)
        depth = d * np.cos(off) - np.sqrt(np.maximum(rad ** 2 - across ** 2, 0.0))
        r = np.where(hit & (depth < r), depth, r)
    r = r + rng.normal(0.0, 0.01, r.shape)
    r[rng.choice(beams, 5, replace=False)] = np.nan  # a few dropped returns
    return scan.replace(ranges=r)


def random_net(n_classes: int, seed: int = 0, in_channels: int = 1, offset_sets: int = 1
               ) -> DrowNet:
    torch.manual_seed(seed)
    net = DrowNet(n_classes, in_channels=in_channels, offset_sets=offset_sets)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.2, 0.2)
        torch.nn.init.normal_(net.head.weight, std=0.1)
    return net.eval()


def median_ms(ts: list[float]) -> float:
    return 1e3 * float(np.median(ts))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--vote-fraction", type=float, default=0.05)
    ap.add_argument("--scans", type=int, default=1,
                    help="scans per input (temporal model when > 1; default 1)")
    ap.add_argument("--per-class-offsets", action="store_true",
                    help="one (dx, dy) per class (network.offsets: per_class, as the shipped "
                         "temporal model): each window votes at a centre per class")
    ap.add_argument("--beams", type=int, default=450,
                    help="beams per scan (450: DROW's S300; others over 270 deg, e.g. 768)")
    ap.add_argument("--precision", choices=("float32", "bfloat16", "auto"), default="float32",
                    help="the fast network's arithmetic (inference.precision; bfloat16 needs "
                         "AMX tiles to be fast)")
    ap.add_argument("--idle-ms", type=float, default=0.0,
                    help="also time detect(scan) after sleeping this long (0: not)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if not args.idle_ms >= 0:  # NaN too
        ap.error(f"--idle-ms must be >= 0, got {args.idle_ms:g}")
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()[0]

    config = DetectorConfig(temporal=TemporalConfig(scans=args.scans),
                            network=NetworkConfig(offsets="per_class" if args.per_class_offsets
                                                  else "shared"),
                            inference=InferenceConfig(precision=args.precision))
    net = random_net(len(config.classes), in_channels=args.scans, offset_sets=config.offset_sets)
    scan = synthetic_scan(beams=args.beams)
    history = ScanHistory(config.temporal)
    pose = (0.0, 0.0, 0.0)
    if args.scans > 1:  # past scans of the same room from 8 cm steps back (1 m/s at 12.5 Hz)
        for k in range(args.scans - 1, 0, -1):
            past = synthetic_scan(seed=k, beams=args.beams).replace(stamp=-0.08 * k)
            history.step(past, (-0.08 * k, 0.0, 0.0), config.cutout.padding_depth, inputs=False)
    pad = config.cutout.padding_depth
    temporal = args.scans > 1
    probe = Detector(net, config)
    _, wins = probe.windows([scan], [history.channels(scan, pose, pad)] if temporal else None)
    probs, _ = probe.run_network(wins[0][scan.valid])
    threshold = float(np.quantile(1.0 - probs[:, 0], 1.0 - args.vote_fraction))
    config = config.model_copy(update={"voting": config.voting.model_copy(
        update={"threshold": threshold})})
    det = Detector(net, config)
    baseline_net = random_net(len(config.classes), in_channels=args.scans,  # same weights, eager
                              offset_sets=config.offset_sets)
    x_all = torch.from_numpy((wins[0] if temporal else wins[0][:, None, :]).copy())
    traced_net = fast_network(baseline_net, prefer="traced")  # frozen TorchScript, for context

    def inputs():
        return [history.channels(scan, pose, pad)] if temporal else None

    def stage_cutout():
        return det.windows([scan], inputs())

    def stage_network(windows):
        return det.run_network(windows)

    def stage_voting(r, probs, offsets):
        keep = scan.valid
        xy = offsets_to_xy(r[keep], scan.angles[keep], offsets)
        return det.to_detections(vote(xy, probs, det.classes, config.voting,
                                      vote_weight(scan.angle_increment, config.voting)))

    def baseline():
        with torch.no_grad():
            return baseline_net(x_all)

    def traced():
        with torch.inference_mode():
            return traced_net(x_all)

    times: dict[str, list[float]] = {k: [] for k in ("cutout", "network", "voting", "total",
                                                     "baseline", "traced")}
    after_idle: list[float] = []
    same_spot: list[float] = []  # the control: the same call at the same place, no sleep
    n_det = n_votes = 0
    for i in range(args.repeats + 5):
        t0 = time.perf_counter()
        filled, w = stage_cutout()
        t1 = time.perf_counter()
        probs, offsets = stage_network(w[0][scan.valid])
        t2 = time.perf_counter()
        dets = stage_voting(filled[0], probs, offsets)
        t3 = time.perf_counter()
        det.detect_batch([scan], inputs())
        t4 = time.perf_counter()
        baseline()
        t5 = time.perf_counter()
        traced()
        t6 = time.perf_counter()
        if args.idle_ms:  # after the baselines, every other round: no sleep, then a sleep
            slept = i % 2 == 1
            if slept:
                time.sleep(args.idle_ms / 1e3)
            t7 = time.perf_counter()
            det.detect_batch([scan], inputs())
            t8 = time.perf_counter()
        if i >= 5:  # warm-up rounds dropped
            for k, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)):
                times[k].append(dt)
            if args.idle_ms:
                (after_idle if slept else same_spot).append(t8 - t7)
        n_det, n_votes = len(dets), int((1 - probs[:, 0] > threshold).sum())

    res = {f"{k}_ms": median_ms(v) for k, v in times.items()}
    if after_idle:
        res.update(after_idle_ms=median_ms(after_idle), idle_ms=args.idle_ms,
                   same_spot_ms=median_ms(same_spot))
    flop = FLOP_PER_WINDOW * int(scan.valid.sum())  # the fast path runs the valid beams only
    flop_all = FLOP_PER_WINDOW * scan.n_beams       # the baseline runs every window
    res.update(beams=scan.n_beams, windows_run=int(scan.valid.sum()), votes=n_votes,
               detections=n_det, threads=torch.get_num_threads(), repeats=args.repeats,
               scans=args.scans, offsets=config.network.offsets, precision=det.precision,
               gflops_network=flop / 1e9 / (res["network_ms"] / 1e3),
               gflops_baseline=flop_all / 1e9 / (res["baseline_ms"] / 1e3),
               load_average=load_before)
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"DROW detector, {scan.n_beams} beams ({res['windows_run']} windows run), "
          f"{n_votes} votes, {n_det} detections, {res['threads']} threads, "
          f"{args.scans} scan(s) per input, {config.network.offsets} offsets, median of "
          f"{args.repeats}")
    print(f"{'stage':<28}{'ms/scan':>10}")
    for key, name in (("cutout", "cutout"), ("network", f"network (fast, {det.precision})"),
                      ("voting", "voting + detections"), ("total", "total detect(scan)"),
                      ("baseline", "baseline: eager PyTorch net"),
                      ("traced", "  (frozen TorchScript net)")):
        print(f"{name:<28}{res[key + '_ms']:>10.2f}")
    if after_idle:
        print(f"{'total, same place, no idle':<28}{res['same_spot_ms']:>10.2f}")
        print(f"{f'total after {args.idle_ms:g} ms idle':<28}{res['after_idle_ms']:>10.2f}")
    print(f"network {res['gflops_network']:.0f} GFLOP/s, baseline {res['gflops_baseline']:.0f} "
          f"GFLOP/s ({flop / 1e9:.2f} GFLOP per {scan.n_beams}-beam scan); "
          f"1-min load average {load_before:.2f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
