"""Scan-to-track latency and drops of `drow-node` over ROS 2, measured from outside the node.

    python benchmarks/node.py [--seconds 60] [--repeats 1] [--cases one two] [--json]
    python benchmarks/node.py --soak [--soak-s 600] [--soak-case one|two] [--json]
    options: [--mir-timing header|log] [--node-threads N] [--node-param NAME:=VALUE ...]
             [--warmup-s 3]

Three processes on a private ROS domain (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a random
ROS_DOMAIN_ID, as tests/ros does): `drow-node --autostart`, a subscriber (this script's
`_listen` mode) and `drow-play --restamp`, which publishes a log at its recorded timing with
every header stamped with its publish time (wall clock). The subscriber records, per laser
topic, the stamps of the scans published, and per `/drow/tracks` cloud its arrival time
(wall clock) and header stamp, which is the stamp of the newest scan the tracks include (one
cloud per processed scan). Latency = arrival - stamp: conversion, detector, tracker,
publishing, the transport both ways and, with two lasers, the reorder window's wait.

Cases:
- `one`: one simulated 450-beam laser at 13 Hz with odometry (`drow-sim`, `/scan` + `/odom`,
  mount 0.25 m ahead of the base);
- `two`: the two MiR lasers of `../shared/realdata/mir_two_scanners.mcap` (541 beams each,
  ~12.7 Hz each, interleaved ~39 ms apart), stationary mode, `config/fusion_mir.yaml` and its
  mounts, the reorder window of config/ros2.yaml (0.1 s; a scan waits until the other laser is
  past it). The log's recorder stalled every ~5 s (log times 120-290 ms apart, then 2-3 scans
  per laser at once) while the scanners' own header stamps are steady (78.8 ms): by default
  (`--mir-timing header`) the log is first re-timed to its header stamps, so the node sees the
  scanners' timing; `--mir-timing log` plays it as recorded, stalls and bursts included.

Per case: latency median / p95 / max (ms) after the first `--warmup-s` seconds, and per laser
the scans published, the scans whose tracks never arrived (drops; the last 0.5 s of scans are
left out, as the reorder window may still hold them when the log ends), and the node's own
counters from its last `/diagnostics` (received, superseded); the node's resident memory
(VmRSS of /proc/PID/status, sampled each second) after the warm-up and at the end. With
`--repeats` > 1 each number is the median over the runs. `--soak` runs one case for `--soak-s`
seconds (the simulated log as long as that; the MiR log looped) and reports the same.

Targets (issue, on the 2 cores): one laser median <= 20 ms, p95 <= 35 ms, no drops; two
lasers p95 <= 60 ms, drops < 1 %; memory flat within 5 % over the soak.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
MIR = REPO.parent / "shared" / "realdata" / "mir_two_scanners.mcap"
MIR_MOUNTS = "[0.4288, 0.2358, 0.785398, -0.3716, -0.2358, -2.347049]"  # config/fusion_mir.yaml
SIM_MOUNT = "[0.25, 0.0, 0.0]"  # the simulator's laser in base_link
SIM_HZ = 13.0
TAIL_S = 0.5
TARGETS = {"one": {"median_ms": 20.0, "p95_ms": 35.0, "drop_pct": 0.0},
           "two": {"p95_ms": 60.0, "drop_pct": 1.0}, "rss_growth_pct": 5.0}


# -- the subscriber (its own process) ---------------------------------------------------------

def listen(topics: list[str]) -> int:
    """Subscribe to the scans, /drow/tracks and /diagnostics; print "ready" once the node
    publishes tracks, and one JSON line of what arrived when a line comes on stdin."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import LaserScan, PointCloud2

    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = rclpy.create_node("bench_listener")
    scans: dict[str, list[tuple[int, float]]] = {t: [] for t in topics}  # (stamp ns, arrival)
    clouds: list[tuple[float, int, int]] = []  # (arrival wall s, stamp ns, tracks)
    diag: dict[str, str] = {}
    periods: list[dict[str, str]] = []  # each /diagnostics period's latency and work time

    def ns(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def on_cloud(m: PointCloud2) -> None:
        clouds.append((time.time(), ns(m.header.stamp), m.width))

    def on_diag(m: DiagnosticArray) -> None:
        for s in m.status:
            if s.hardware_id == "drow-node":
                diag.clear()
                diag.update({kv.key: kv.value for kv in s.values})
                periods.append({k: v for k, v in diag.items() if k.endswith("ms_median")
                                or k.endswith("ms_p95")})

    node.create_subscription(PointCloud2, "/drow/tracks", on_cloud, reliable)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, reliable)
    for t in topics:
        node.create_subscription(LaserScan, t, lambda m, t=t: scans[t].append(
            (ns(m.header.stamp), time.time())), reliable)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.readline(), stop.set()), daemon=True).start()
    ready = False
    while not stop.is_set() and rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.05)
        if not ready and node.count_publishers("/drow/tracks") > 0:
            ready = True
            print("ready", flush=True)
    print(json.dumps({"scans": scans, "clouds": clouds, "diagnostics": diag,
                      "periods": periods}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


# -- the driver ---------------------------------------------------------------------------------

def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process so far (/proc/PID/stat)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def sim_log(tmp: Path, seconds: float) -> Path:
    """One simulated recording of `seconds` at 13 Hz (config/sim.yaml, as one recording)."""
    import yaml

    n = int(round(seconds * SIM_HZ))
    cfg = yaml.safe_load((REPO / "config" / "sim.yaml").read_text())
    cfg["recording"]["scans_per_recording"] = max(n, cfg["recording"]["scans_per_recording"])
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "sim.yaml").write_text(yaml.safe_dump(cfg))
    subprocess.run([str(BIN / "drow-sim"), "--out", str(tmp), "--split", "test", "--scans",
                    str(n), "--seed", "0", "--format", "mcap", "--quiet", "--config",
                    str(tmp / "sim.yaml")], check=True, capture_output=True, cwd=REPO)
    (log,) = (tmp / "test").glob("*.mcap")
    return log


def retimed(log: Path, topics: list[str], out: Path) -> Path:
    """`topics` of `log` rewritten with log time = header stamp (in stamp order)."""
    from drow_detect.data import ros_convert as rc
    from drow_detect.data.mcap_io import McapLog, McapLogWriter

    rows = []
    for r in McapLog(log).records(topics=topics):
        h = r.decoded.header.stamp
        rows.append((h.sec * 1_000_000_000 + h.nanosec, r.topic, r.schema.name,
                     rc.message_dict(r.decoded)))
    rows.sort(key=lambda x: x[0])
    out.parent.mkdir(parents=True, exist_ok=True)
    with McapLogWriter(out) as w:
        for ns, topic, type_name, msg in rows:
            w.write(topic, type_name, msg, ns * 1e-9, log_time_ns=ns)
    return out


def case_setup(case: str, tmp: Path, seconds: float, mir_timing: str = "header") -> dict:
    """The log, its topics and the node's parameters of a case."""
    if case == "one":
        return {"log": sim_log(tmp, seconds), "topics": ["/scan"], "play": ["/scan", "/odom"],
                "loop": False,
                "params": [f"laser_mounts:={SIM_MOUNT}", "odometry_source:=odometry"]}
    if not MIR.is_file():
        raise FileNotFoundError(f"{MIR} is absent: the two-laser case needs it")
    play = ["front_laser_link", "back_laser_link"]
    log = MIR if mir_timing == "log" else retimed(MIR, play, tmp / "mir_header_timed.mcap")
    return {"log": log, "topics": ["/front_laser_link", "/back_laser_link"],
            "play": ["front_laser_link", "back_laser_link"], "loop": True,
            "params": ["laser_topics:=[/front_laser_link, /back_laser_link]",
                       f"laser_mounts:={MIR_MOUNTS}", "odometry_source:=stationary",
                       f"fusion_config:={REPO / 'config' / 'fusion_mir.yaml'}"]}


def stop(p: subprocess.Popen, timeout: float = 15.0) -> tuple[str, str]:
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    try:
        return p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        return p.communicate()


def run_case(case: str, setup: dict, seconds: float, warmup_s: float,
             node_threads: int | None = None, node_params: Sequence[str] = ()) -> dict:
    """One run: node, subscriber, player for `seconds`; the raw observations, summarised."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(random.SystemRandom().randint(1, 200)),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
           "PYTHONUNBUFFERED": "1"}
    node_env = {**env, **({"OMP_NUM_THREADS": str(node_threads)} if node_threads else {})}
    node_cmd = [str(BIN / "drow-node"), "--autostart", "--ros-args", "--params-file",
                str(REPO / "config" / "ros2.yaml")]
    for p in [*setup["params"], *node_params]:
        node_cmd += ["-p", p]
    popen = dict(cwd=REPO, env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    node_log = tempfile.TemporaryFile("w+")  # a file, not a pipe: a long run's log never blocks
    node = subprocess.Popen(node_cmd, **{**popen, "env": node_env, "stdout": node_log,
                                         "stderr": subprocess.STDOUT})
    listener = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "_listen",
                                 *setup["topics"]], stdin=subprocess.PIPE, **popen)
    procs = [node, listener]
    ready = threading.Event()

    def watch_node() -> None:  # a node that dies before it is up must not leave us waiting
        node.wait()
        if not ready.is_set() and listener.poll() is None:
            listener.kill()

    threading.Thread(target=watch_node, daemon=True).start()
    try:
        t_ready = time.monotonic()
        line = listener.stdout.readline()  # the node is active (publishes tracks)
        ready.set()
        if node.poll() is not None:
            node_log.seek(0)
            raise RuntimeError(f"drow-node exited ({node.returncode}) before it published "
                               f"tracks: {node_log.read()[-2000:]}")
        if line.strip() != "ready":
            raise RuntimeError(f"listener: {line!r} {listener.stderr.read()[-2000:]}")
        startup_s = time.monotonic() - t_ready
        samples: list[tuple[float, int]] = []
        cpu: dict[str, list[float]] = {}  # process -> [CPU s at the first sample, at the last]
        done = threading.Event()

        def sample() -> None:
            while not done.wait(1.0):
                kib = rss_kib(node.pid)
                if kib is not None:
                    samples.append((time.monotonic(), kib))
                for name, proc in (("node", node), ("player", player), ("listener", listener)):
                    c = cpu_s(proc.pid) if proc.poll() is None else None
                    if c is not None:
                        cpu.setdefault(name, [c, c])[1] = c

        sampler = threading.Thread(target=sample, daemon=True)
        play_cmd = [str(BIN / "drow-play"), str(setup["log"]), "--restamp", "--wait-s", "2",
                    "--topics", *setup["play"], *(["--loop"] if setup["loop"] else [])]
        load0 = os.getloadavg()
        player = subprocess.Popen(play_cmd, **popen)
        procs.append(player)
        t_play = time.monotonic() + 2.0  # after --wait-s
        sampler.start()
        try:  # a looped log is stopped after `seconds` of playing; a simulated one ends
            player.wait(timeout=seconds + (3.0 if setup["loop"] else 30.0))
        except subprocess.TimeoutExpired:
            stop(player)
        t_end = time.monotonic()
        time.sleep(2.0)  # the last tracks and a diagnostics period
        done.set()
        load1 = os.getloadavg()
        out, err = listener.communicate(input="stop\n", timeout=30)
        if listener.returncode != 0:
            raise RuntimeError(f"listener failed:\n{err[-2000:]}")
        seen = json.loads(out.strip().splitlines()[-1])
        stop(node)
        node_log.seek(0)
        node_err = node_log.read()
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        node_log.close()
    res = summarise(seen, samples, t_play, t_end, warmup_s)
    n_scans = max(1, sum(x["published"] for x in res["lasers"].values()))
    res["cpu_ms_per_scan"] = {k: round(1e3 * (b - a) / n_scans, 2) for k, (a, b) in cpu.items()}
    res.update(case=case, startup_s=round(startup_s, 1), loadavg_1min=[load0[0], load1[0]],
               node_warnings=[ln for ln in node_err.splitlines() if "WARN" in ln][-5:])
    return res


def summarise(seen: dict, samples: list[tuple[float, int]], t_play: float, t_end: float,
              warmup_s: float) -> dict:
    scans = {t: sorted(s for s, _ in v) for t, v in seen["scans"].items()}
    topic_of = {s: t for t, v in scans.items() for s in v}
    every = sorted(topic_of)
    if not every:
        raise RuntimeError("the subscriber saw no scan")
    first, last = every[0], every[-1]
    warm = first + int(warmup_s * 1e9)
    tail = last - int(TAIL_S * 1e9)
    arrived: set[int] = set()
    lat = []
    unmatched = 0
    for arrival, stamp, _ in seen["clouds"]:
        if stamp not in topic_of:
            unmatched += 1
            continue
        arrived.add(stamp)
        if stamp >= warm:
            lat.append(1e3 * (arrival - stamp * 1e-9))
    diag = seen["diagnostics"]
    lasers = {}
    for t, v in scans.items():
        counted = [s for s in v if s <= tail]
        dropped = sum(s not in arrived for s in counted)
        lasers[t] = {"published": len(v), "dropped": dropped,
                     "drop_pct": round(100.0 * dropped / max(1, len(counted)), 2),
                     "node_received": int(float(diag.get(f"received{t}", 0))),
                     "node_superseded": int(float(diag.get(f"superseded{t}", 0)))}
    ms = np.array(lat)
    # where the time goes: the scans' transport (player -> this subscriber, as to the node),
    # and the node's own numbers per diagnostics period (node clock - stamp once the tracks are out;
    # Pipeline.scan's work time), as medians over the periods after the warm-up
    transport = [1e3 * (a - s_ * 1e-9) for v in seen["scans"].values() for s_, a in v
                 if s_ >= warm]
    periods = seen.get("periods", [])[int(warmup_s):]
    breakdown = {"scan_transport_ms_median": round(float(np.median(transport)), 2)
                 if transport else None}
    for k in ("latency_ms_median", "latency_ms_p95", "work_ms_median"):
        v = [float(x[k]) for x in periods if k in x]
        breakdown[f"node_{k}"] = round(statistics.median(v), 2) if v else None
    res = {"scans_s": round((last - first) * 1e-9, 1), "clouds": len(seen["clouds"]),
           "unmatched_clouds": unmatched, "lasers": lasers, "breakdown": breakdown,
           "drop_pct": round(100.0 * sum(x["dropped"] for x in lasers.values())
                             / max(1, sum(x["published"] for x in lasers.values())), 2),
           "node_counters": {k: v for k, v in diag.items()
                             if k in ("scans", "tracked", "late", "repeated", "no_odometry",
                                      "resets", "odometry_jumps", "time_jumped_back",
                                      "step_failed")}}
    if ms.size:
        res.update(median_ms=round(float(np.median(ms)), 2),
                   p95_ms=round(float(np.percentile(ms, 95)), 2),
                   p99_ms=round(float(np.percentile(ms, 99)), 2),
                   max_ms=round(float(ms.max()), 2), latencies=int(ms.size))
    during = [k for t, k in samples if t_play <= t <= t_end]
    after_warm = [k for t, k in samples if t_play + warmup_s <= t <= t_end]
    if during:
        start = (after_warm or during)[0]
        res.update(rss_start_mib=round(start / 1024, 1), rss_end_mib=round(during[-1] / 1024, 1),
                   rss_max_mib=round(max(during) / 1024, 1),
                   rss_growth_pct=round(100.0 * (during[-1] - start) / start, 2))
        later = [k for t, k in samples if t_play + 60.0 <= t <= t_end]
        if t_end - t_play > 120.0 and later:  # a long run: also the growth after its 1st minute
            res.update(rss_60s_mib=round(later[0] / 1024, 1),
                       rss_growth_after_60s_pct=round(100.0 * (during[-1] - later[0])
                                                      / later[0], 2))
    return res


def median_of(runs: list[dict]) -> dict:
    """The runs' numbers as medians (per laser too); the rest from the first run."""
    out = dict(runs[0])
    for k, v in runs[0].items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and all(k in r for r in runs):
            out[k] = statistics.median(r[k] for r in runs)
    out["lasers"] = {t: {k: statistics.median(r["lasers"][t][k] for r in runs) for k in x}
                     for t, x in runs[0]["lasers"].items()}
    out["repeats"] = len(runs)
    return out


def table(results: list[dict]) -> str:
    head = (f"{'case':<26} {'median':>7} {'p95':>7} {'max':>7} {'laser':<18} {'pub':>6} "
            f"{'drop':>5} {'drop%':>6} {'super':>6} {'RSS MiB start/end':>18} {'load':>10}")
    lines = [head, f"{'':<26} {'(ms, stamp -> tracks arrival)':<23}"]
    names = {"one": "1 laser, 13 Hz, odom", "two": "2 MiR lasers, stationary"}
    for r in results:
        name = names[r["case"]] + (" SOAK" if r.get("soak") else "")
        for i, (t, x) in enumerate(r["lasers"].items()):
            lead = (f"{name:<26} {r.get('median_ms', float('nan')):7.1f} "
                    f"{r.get('p95_ms', float('nan')):7.1f} {r.get('max_ms', float('nan')):7.1f}"
                    if i == 0 else " " * 50)
            tail = (f"{r.get('rss_start_mib', 0):8.1f}/{r.get('rss_end_mib', 0):<8.1f} "
                    f"{r['loadavg_1min'][0]:4.2f}/{r['loadavg_1min'][1]:<4.2f}" if i == 0 else "")
            lines.append(f"{lead} {t:<18} {x['published']:6.0f} {x['dropped']:5.0f} "
                         f"{x['drop_pct']:6.2f} {x['node_superseded']:6.0f} {tail:>29}")
    return "\n".join(lines)


def verdicts(results: list[dict]) -> list[str]:
    out = []
    for r in results:
        t = TARGETS[r["case"]]
        checks = []
        if "median_ms" in t:
            checks.append(("median <= %g ms" % t["median_ms"], r.get("median_ms", 1e9)
                           <= t["median_ms"], r.get("median_ms")))
        checks.append(("p95 <= %g ms" % t["p95_ms"], r.get("p95_ms", 1e9) <= t["p95_ms"],
                       r.get("p95_ms")))
        if t["drop_pct"] == 0:
            checks.append(("no drops", r["drop_pct"] == 0, r["drop_pct"]))
        else:
            checks.append((f"drops < {t['drop_pct']:g} %", r["drop_pct"] < t["drop_pct"],
                           r["drop_pct"]))
        if r.get("soak"):
            checks.append((f"RSS within {TARGETS['rss_growth_pct']:g} %",
                           abs(r.get("rss_growth_pct", 1e9)) <= TARGETS["rss_growth_pct"],
                           r.get("rss_growth_pct")))
        out.append(f"{r['case']}{' soak' if r.get('soak') else ''}: " + "; ".join(
            f"{name} {'met' if ok else 'NOT met'} ({v})" for name, ok, v in checks))
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["_listen"]:
        return listen(argv[1:])
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0,
                   help="playing time per case (default 60; the MiR log is 58 s, looped)")
    p.add_argument("--repeats", type=int, default=1, help="runs per case (medians over them)")
    p.add_argument("--cases", nargs="+", choices=["one", "two"], default=["one", "two"])
    p.add_argument("--warmup-s", type=float, default=3.0,
                   help="latencies of the first S seconds of scans are left out (default 3)")
    p.add_argument("--soak", action="store_true", help="only the soak run (see --soak-s)")
    p.add_argument("--soak-s", type=float, default=600.0, help="soak length (default 600 s)")
    p.add_argument("--soak-case", choices=["one", "two"], default="one")
    p.add_argument("--mir-timing", choices=["header", "log"], default="header",
                   help="play the MiR log at its header stamps (default) or as recorded")
    p.add_argument("--node-threads", type=int, metavar="N",
                   help="OMP_NUM_THREADS=N for the node (torch's threads; default: unset)")
    p.add_argument("--node-param", action="append", default=[], metavar="NAME:=VALUE",
                   help="one more drow-node parameter (repeatable), e.g. heap_trim_period_s:=0.0")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    for np_ in args.node_param:
        if ":=" not in np_:
            p.error(f"--node-param {np_!r}: expected NAME:=VALUE")
    cases = [args.soak_case] if args.soak else args.cases
    seconds = args.soak_s if args.soak else args.seconds
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in cases:
            setup = case_setup(case, Path(tmp) / case, seconds, args.mir_timing)
            runs = [run_case(case, setup, seconds, args.warmup_s, args.node_threads,
                             args.node_param) for _ in range(args.repeats)]
            r = median_of(runs)
            r.update(soak=args.soak, mir_timing=args.mir_timing if case == "two" else None,
                     node_threads=args.node_threads, node_params=args.node_param)
            results.append(r)
    if args.json:
        print(json.dumps({"results": results, "verdicts": verdicts(results)}))
        return 0
    print(table(results))
    print(f"(latency after the first {args.warmup_s:g} s; drops: scans whose tracks never "
          f"arrived, the last {TAIL_S:g} s left out; super: the node's superseded count; "
          f"load: 1-min loadavg at start/end; {cores()} cores)")
    for r in results:
        print(f"{r['case']}: {r['clouds']} track clouds over {r['scans_s']} s of scans, node "
              f"start {r['startup_s']} s, node counters {r['node_counters']}, "
              f"{r['breakdown']}, CPU ms per scan {r['cpu_ms_per_scan']}"
              + (f", RSS growth {r['rss_growth_pct']} %" if "rss_growth_pct" in r else "")
              + (f" ({r['rss_growth_after_60s_pct']} % after the first minute, from "
                 f"{r['rss_60s_mib']} MiB)" if "rss_60s_mib" in r else ""))
        for w in r["node_warnings"]:
            print(f"  node: {w[:160]}")
    print("\n".join(verdicts(results)))
    return 0


def cores() -> int:
    return len(os.sched_getaffinity(0))


if __name__ == "__main__":
    sys.exit(main())
