"""Real vs simulated scans, side by side: `drow-eval realstats`.

    drow-eval realstats --real FILE.mcap ... --sim [NAME=]PATH ... --out DIR [--max-scans N]

Each --real / --sim argument is one source: an MCAP file, a folder of them or a glob, optionally
named `NAME=PATH` (default name: the file's stem or the folder's name); every LaserScan topic of a
file counts. Per source, from at most `--max-scans` scans per topic (evenly spread over the file):

- cluster sizes: points per cluster after a jump-distance segmentation (consecutive valid points
  closer than `--jump` m, 0.13 m as leg_tracker's default, form one cluster), for clusters whose
  centroid is 0.3-8 m away (the range every laser here covers);
- returns per labelled object by distance: valid points within the class radius of each ground-
  truth centre (`/ground_truth/objects`; person 0.35 m, walker 0.55 m, wheelchair 0.65 m), and the
  share of labelled persons seen by fewer than 10 returns;
- no-return beams: their share of all beams, and how they are written (0, NaN, inf, above
  range_max, below range_min);
- edge artefacts: the share of depth edges (jumps of more than 0.5 m between neighbouring valid
  beams) that have a point between the two surfaces (more than 0.1 m from both), i.e. a mixed
  pixel or veiling point (see `edge_stats`).

Writes DIR/realstats.json and DIR/realstats.png (four panels).
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from drow_detect.outputs import OutputError, check_output_folder

CLASS_RADIUS = {"person": 0.35, "walker": 0.55, "wheelchair": 0.65}
DIST_BINS = np.arange(0.0, 9.0, 1.0)  # 0-1, 1-2, ..., 7-8 m
SIZE_BINS = [1, 2, 3, 4, 5, 7, 10, 15, 25, 50, 10 ** 9]  # left edges; last bin = 50+
CLUSTER_RANGE = (0.3, 8.0)
EDGE_JUMP_M = 0.5
BETWEEN_M = 0.1


def _sources(args: list[str]) -> list[tuple[str, list[Path]]]:
    out = []
    for a in args:
        name, _, path = a.partition("=") if "=" in a else ("", "", a)
        p = Path(path)
        if p.is_dir():
            files = sorted(p.rglob("*.mcap"))
            name = name or p.name
        else:
            files = sorted(Path(f) for f in glob.glob(path)) if any(c in path for c in "*?[") else [p]
            name = name or (files[0].stem if len(files) == 1 else p.parent.name)
        missing = [f for f in files if not f.is_file()]
        if not files or missing:
            raise FileNotFoundError(f"realstats: no MCAP file at {path}")
        out.append((name, files))
    return out


def segment(scan, jump: float) -> list[np.ndarray]:
    """Clusters (arrays of points (k, 2)) of consecutive valid points closer than `jump`."""
    pts = scan.points(only_valid=False)
    ok = scan.valid
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    p = pts[idx]
    gap = np.hypot(*np.diff(p, axis=0).T) > jump
    cuts = np.flatnonzero(gap) + 1
    return np.split(p, cuts)


def no_return_codes(scan) -> dict[str, int]:
    r = scan.ranges
    bad = ~scan.valid
    with np.errstate(invalid="ignore"):
        return {"nan": int((bad & np.isnan(r)).sum()), "inf": int((bad & np.isinf(r)).sum()),
                "zero": int((bad & (r == 0)).sum()),
                "above_max": int((bad & np.isfinite(r) & (r > scan.range_max)).sum()),
                "below_min": int((bad & np.isfinite(r) & (r > 0) & (r < scan.range_min)).sum())}


def edge_stats(scan) -> tuple[int, int]:
    """(depth edges, edges with a point between the two surfaces).

    A point between: the middle of three consecutive valid beams whose outer two differ by more
    than EDGE_JUMP_M, more than BETWEEN_M from both. Each such point is one edge; every other jump
    of more than EDGE_JUMP_M between two consecutive valid beams (neither of them such a point) is
    one clean edge."""
    r = scan.ranges
    v = scan.valid
    n = r.size
    tri = v[:-2] & v[1:-1] & v[2:]
    a, m, b = r[:-2], r[1:-1], r[2:]
    with np.errstate(invalid="ignore"):
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        between = tri & (hi - lo > EDGE_JUMP_M) & (m > lo + BETWEEN_M) & (m < hi - BETWEEN_M)
        mid = np.zeros(n, bool)
        mid[1:-1] = between
        pair = v[:-1] & v[1:] & (np.abs(np.diff(r)) > EDGE_JUMP_M) & ~mid[:-1] & ~mid[1:]
    nb = int(between.sum())
    return int(pair.sum()) + nb, nb


def _pick(n: int, k: int) -> set[int]:
    return set(range(n)) if n <= k else set(np.linspace(0, n - 1, k).round().astype(int).tolist())


def source_stats(files: list[Path], max_scans: int, jump: float) -> dict:
    from drow_detect.data.mcap_io import McapLog

    sizes: list[int] = []
    returns: dict[str, list[tuple[float, int]]] = defaultdict(list)
    codes: dict[str, int] = defaultdict(int)
    n_beams = n_scans = n_edges = n_between = 0
    lasers = set()
    for f in files:
        log = McapLog(f)
        topics = log.scan_topics()
        counts = {t: log.topics()[t].count for t in topics}
        gt = {}
        if "/ground_truth/objects" in log.topics():
            from drow_detect.data import ros_convert as rc

            gt = {rc.stamp_to_ns(st): fr for st, _, fr in log.ground_truth()}
        for t in topics:
            n_total = counts.get(t) or sum(1 for _ in log.scans(t))
            keep = _pick(n_total, max_scans)
            for i, scan in enumerate(log.scans(t)):
                if i not in keep:
                    continue
                lasers.add((scan.n_beams, round(math.degrees(scan.angle_increment), 3),
                            round(scan.range_max, 1)))
                n_scans += 1
                n_beams += scan.n_beams
                for k, v in no_return_codes(scan).items():
                    codes[k] += v
                e, b = edge_stats(scan)
                n_edges += e
                n_between += b
                for c in segment(scan, jump):
                    d = float(np.hypot(*c.mean(axis=0)))
                    if CLUSTER_RANGE[0] <= d <= CLUSTER_RANGE[1]:
                        sizes.append(len(c))
                frame = gt.get(int(round(scan.stamp * 1e9)))
                if frame is not None and frame.objects:
                    pts = scan.points()
                    for o in frame.objects:
                        rad = CLASS_RADIUS.get(o.cls, 0.4)
                        n = int((np.hypot(pts[:, 0] - o.x, pts[:, 1] - o.y) <= rad).sum())
                        returns[o.cls].append((float(math.hypot(o.x, o.y)), n))
    sizes_a = np.array(sizes, dtype=np.int64)
    hist = np.histogram(sizes_a, bins=SIZE_BINS)[0] if sizes_a.size else np.zeros(len(SIZE_BINS) - 1)
    by_dist = {}
    for cls, rows in returns.items():
        a = np.array(rows, dtype=np.float64).reshape(-1, 2)
        bins = []
        for lo, hi in zip(DIST_BINS[:-1], DIST_BINS[1:]):
            sel = a[(a[:, 0] >= lo) & (a[:, 0] < hi), 1]
            bins.append(None if sel.size < 3 else
                        {"lo": float(lo), "hi": float(hi), "n": int(sel.size),
                         "q25": float(np.percentile(sel, 25)), "median": float(np.median(sel)),
                         "q75": float(np.percentile(sel, 75))})
        by_dist[cls] = {"objects": int(len(a)), "under_10_returns": float((a[:, 1] < 10).mean())
                        if len(a) else None, "median_returns": float(np.median(a[:, 1])) if len(a) else None,
                        "by_distance": bins}
    no_ret = sum(codes.values())
    return {
        "files": [str(f) for f in files], "scans": n_scans,
        "lasers": [{"n_beams": n, "increment_deg": inc, "range_max": rm} for n, inc, rm in sorted(lasers)],
        "clusters": {"count": int(sizes_a.size), "per_scan": sizes_a.size / max(n_scans, 1),
                     "median_points": float(np.median(sizes_a)) if sizes_a.size else None,
                     "share_1_2_points": float((sizes_a <= 2).mean()) if sizes_a.size else None,
                     "hist_left_edges": SIZE_BINS[:-1],
                     "hist_share": (hist / max(hist.sum(), 1)).tolist()},
        "returns": by_dist,
        "no_return": {"share": no_ret / max(n_beams, 1),
                      "codes_share": {k: v / max(no_ret, 1) for k, v in codes.items()}},
        "edges": {"per_scan": n_edges / max(n_scans, 1), "between_share": n_between / max(n_edges, 1)},
    }


def plot(stats: dict[str, dict], kinds: dict[str, str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(stats)
    cmap_r, cmap_s = plt.get_cmap("Blues"), plt.get_cmap("Oranges")
    nr = max(1, sum(k == "real" for k in kinds.values()))
    ns = max(1, sum(k == "sim" for k in kinds.values()))
    colours, ir, is_ = {}, 0, 0
    for n in names:
        if kinds[n] == "real":
            colours[n] = cmap_r(0.45 + 0.5 * ir / max(nr - 1, 1)); ir += 1
        else:
            colours[n] = cmap_s(0.45 + 0.5 * is_ / max(ns - 1, 1)); is_ += 1
    fig, ax = plt.subplots(2, 2, figsize=(14, 10), layout="constrained")
    # cluster sizes
    a = ax[0, 0]
    labels = [f"{lo}" if hi - lo == 1 else (f"{lo}-{hi - 1}" if hi < 10 ** 8 else f"{lo}+")
              for lo, hi in zip(SIZE_BINS[:-1], SIZE_BINS[1:])]
    w = 0.8 / len(names)
    x = np.arange(len(labels))
    for j, n in enumerate(names):
        a.bar(x + (j - (len(names) - 1) / 2) * w, stats[n]["clusters"]["hist_share"], w,
              color=colours[n], label=n, hatch="" if kinds[n] == "real" else "//", edgecolor="k", lw=0.3)
    a.set_xticks(x, labels)
    a.set_xlabel("points per cluster (jump segmentation, centroid 0.3-8 m)")
    a.set_ylabel("share of clusters")
    a.set_title("cluster sizes")
    a.legend(fontsize=7, ncol=2)
    # returns per person by distance
    a = ax[0, 1]
    for n in names:
        for cls, ls in (("person", "-"), ("wheelchair", "--"), ("walker", ":")):
            rows = stats[n]["returns"].get(cls)
            if not rows:
                continue
            pts = [(0.5 * (b["lo"] + b["hi"]), b["median"], b["q25"], b["q75"]) for b in rows["by_distance"] if b]
            if not pts:
                continue
            d, med, q1, q3 = map(np.array, zip(*pts))
            a.plot(d, med, ls, marker="o", ms=3, color=colours[n], label=f"{n} {cls}")
            if cls == "person":
                a.fill_between(d, q1, q3, color=colours[n], alpha=0.15)
    a.axhline(10, color="0.5", lw=0.8)
    a.set_yscale("log")
    a.set_xlabel("distance of the labelled centre (m)")
    a.set_ylabel("returns within the class radius (median, person: IQR)")
    a.set_title("returns per labelled object by distance")
    a.legend(fontsize=6, ncol=2)
    # no-return share by code
    a = ax[1, 0]
    codes = ["zero", "nan", "inf", "above_max", "below_min"]
    bottom = np.zeros(len(names))
    for k, c in zip(codes, ("tab:grey", "tab:purple", "tab:red", "tab:olive", "tab:cyan")):
        v = np.array([stats[n]["no_return"]["share"] * stats[n]["no_return"]["codes_share"].get(k, 0.0)
                      for n in names])
        a.bar(np.arange(len(names)), v, bottom=bottom, color=c, label=k)
        bottom += v
    a.set_xticks(np.arange(len(names)), names, rotation=30, ha="right", fontsize=7)
    a.set_ylabel("share of beams")
    a.set_title("no-return beams, by how they are written")
    a.legend(fontsize=7)
    # edge artefacts
    a = ax[1, 1]
    v = [stats[n]["edges"]["between_share"] for n in names]
    a.bar(np.arange(len(names)), v, color=[colours[n] for n in names], edgecolor="k", lw=0.3)
    a.set_xticks(np.arange(len(names)), names, rotation=30, ha="right", fontsize=7)
    a.set_ylabel(f"share of depth edges (> {EDGE_JUMP_M} m) with a point between the surfaces")
    a.set_title("edge artefacts (mixed pixels, veiling)")
    fig.suptitle("real (blue) vs simulated (orange, hatched) 2D laser scans")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-eval realstats", description=__doc__.split("\n")[0])
    p.add_argument("--real", nargs="+", default=[], metavar="[NAME=]PATH", help="real MCAP sources")
    p.add_argument("--sim", nargs="+", default=[], metavar="[NAME=]PATH", help="simulated MCAP sources")
    p.add_argument("--out", required=True, type=Path, help="output folder (created)")
    p.add_argument("--max-scans", type=int, default=300, help="scans per topic and file (evenly spread)")
    p.add_argument("--jump", type=float, default=0.13, help="segmentation jump distance (m)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if not args.real and not args.sim:
        print("drow-eval realstats: give --real and/or --sim sources", file=sys.stderr)
        return 2
    try:
        sources = [(n, f, "real") for n, f in _sources(args.real)] + \
                  [(n, f, "sim") for n, f in _sources(args.sim)]
        check_output_folder(args.out, [f for _, files, _ in sources for f in files])
    except (FileNotFoundError, OutputError) as exc:
        print(f"drow-eval realstats: error: {exc}", file=sys.stderr)
        return 2
    stats, kinds = {}, {}
    for name, files, kind in sources:
        while name in stats:
            name += "'"
        stats[name] = {"kind": kind, **source_stats(files, args.max_scans, args.jump)}
        kinds[name] = kind
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "realstats.json").write_text(json.dumps(stats, indent=1))
    plot(stats, kinds, args.out / "realstats.png")
    for n, s in stats.items():
        person = s["returns"].get("person") or {}
        print(f"{n:28s} {s['kind']:4s} scans {s['scans']:5d}  clusters/scan {s['clusters']['per_scan']:5.1f} "
              f"median {s['clusters']['median_points']}  1-2pt {s['clusters']['share_1_2_points'] or 0:.2f}  "
              f"no-return {s['no_return']['share']:.3f}  edge-between {s['edges']['between_share']:.3f}  "
              f"persons<10 {person.get('under_10_returns')}")
    print(f"drow-eval realstats: wrote {args.out / 'realstats.json'} and {args.out / 'realstats.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
