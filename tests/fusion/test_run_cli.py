"""drow-run on a simulated log: tracks in odom at the objects, deterministic, never lossy."""

import numpy as np
import pytest

from drow_detect.data.mcap_io import McapLog
from drow_detect.poses import compose, relative
from evaluation.sim.cli import main as sim_main
from fusion.messages import detections_dtype, tracks_from_cloud

CLASSES = ("wheelchair", "walker", "person")
from fusion.run_cli import main as run_main


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim")
    assert sim_main(["--out", str(root), "--split", "test", "--scans", "80", "--seed", "3",
                     "--format", "mcap"]) == 0
    (log,) = sorted((root / "test").glob("*.mcap"))
    return log


@pytest.fixture(scope="module")
def run_output(sim_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out.mcap"
    assert run_main([str(sim_log), "--out", str(out), "--jsonl", str(out.with_suffix(".jsonl")),
                     "-q"]) == 0
    return out


def _stamp(msg) -> float:
    return round(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, 6)


@pytest.fixture(scope="module")
def scan_match_output(sim_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("run_sm") / "out.mcap"
    assert run_main([str(sim_log), "--out", str(out), "--scan-match", "-q"]) == 0
    return out


def test_tracks_are_published_in_odom_at_the_simulated_objects(run_output):
    """Every simulated object the detector found (a detection within 0.3 m in the laser frame)
    has a track at its true place in odom, the truth moved there by the log's own odometry and
    mount (an independent path from the pipeline's): a frame error would move it by metres."""
    _check_tracks_at_objects(run_output, relative_to_first=False)


def test_scan_matching_odometry_puts_the_tracks_at_the_simulated_objects(scan_match_output,
                                                                          capsys):
    """The same run with the log's odometry ignored (`--scan-match`): the laser's own scans
    give the motion, odom starting at the first scan's base. The truth goes to odom by the log's
    wheel odometry relative to that first scan (noisy by about 1 % of the distance driven)."""
    _check_tracks_at_objects(scan_match_output, relative_to_first=True)


def _check_tracks_at_objects(path, relative_to_first: bool) -> None:
    log = McapLog(path)
    topics = log.topics()
    for t in ("/scan", "/odom", "/tf", "/tf_static", "/ground_truth/objects",
              "/drow/tracks", "/drow/tracks/poses", "/drow/tracks/markers",
              "/drow/detections/scan", "/diagnostics"):
        assert t in topics, t
    assert topics["/drow/tracks"].count == topics["/scan"].count == 80
    odom = {round(p.stamp, 6): (p.x, p.y, p.phi) for p in log.odometry("/odom")}
    if relative_to_first:
        origin = odom[min(_stamp(m) for _, _, m in log.messages(["/scan"]))]
        odom = {t: relative(origin, p) for t, p in odom.items()}
    (mount,) = [(p.x, p.y, p.phi) for p in log.transforms(["/tf_static"])]
    truth = {round(stamp, 6): np.array([[o.x, o.y] for o in f.objects]).reshape(-1, 2)
             for stamp, _, f in log.ground_truth()}
    found = {}
    for _, _, msg in log.messages(["/drow/detections/scan"]):
        pts = np.frombuffer(bytes(msg.data), dtype=detections_dtype(CLASSES))
        dets = np.stack([pts["x"], pts["y"]], 1)[pts["score"] >= 0.5]
        objs = truth[_stamp(msg)]
        found[_stamp(msg)] = [o for o in objs
                              if len(dets) and np.hypot(*(dets - o).T).min() < 0.3]
    first = min(found)
    errors = []
    for _, _, msg in log.messages(["/drow/tracks"]):
        assert msg.header.frame_id == "odom"
        stamp = _stamp(msg)
        tracks = np.array([[t["x"], t["y"]] for t in tracks_from_cloud(msg)]).reshape(-1, 2)
        if stamp - first < 1.0:
            continue  # tracks confirm after a few scans
        laser = compose(odom[stamp], mount)
        for o in found[stamp]:
            where = np.array(compose(laser, (o[0], o[1], 0.0))[:2])
            errors.append(np.hypot(*(tracks - where).T).min() if len(tracks) else np.inf)
    assert len(errors) > 40
    errors = np.array(errors)
    assert np.median(errors) < 0.15 and np.mean(errors < 0.4) > 0.85, np.sort(errors)


def test_the_output_is_deterministic_and_the_input_copied_unchanged(sim_log, run_output,
                                                                     tmp_path, capsys):
    again = tmp_path / "again.mcap"
    assert run_main([str(sim_log), "--out", str(again), "-q"]) == 0
    summary = capsys.readouterr().out
    assert "80 scans, 80 tracked" in summary and "odometry: Odometry topic /odom;" in summary
    assert again.read_bytes() == run_output.read_bytes()
    from drow_detect.data import ros_convert as rc
    src = [(t, lt, rc.message_dict(m)) for t, lt, m in McapLog(sim_log).messages()]
    out = [(t, lt, rc.message_dict(m)) for t, lt, m in McapLog(again).messages()
           if not t.startswith("/drow/") and t != "/diagnostics"]
    assert out == src

    def stored(path, ours=False):  # each message as stored: bytes, times, schema, metadata
        return [(r.topic, r.message.log_time, r.message.publish_time, r.message.sequence,
                 bytes(r.message.data), r.schema.name, r.schema.data, r.channel.metadata)
                for r in McapLog(path).records(decode=False)
                if ours or not (r.topic.startswith("/drow/") or r.topic == "/diagnostics")]
    assert stored(again) == stored(sim_log)  # copied byte for byte, not re-encoded
    assert {"/scan", "/odom"} <= {r[0] for r in stored(again)}


def test_a_truncated_log_gives_the_output_of_what_was_readable(sim_log, tmp_path, capsys):
    from drow_detect.data import ros_convert as rc
    from drow_detect.data.mcap_io import McapLogWriter
    small = tmp_path / "small_chunks.mcap"  # the same log in small chunks: a cut keeps some
    src = McapLog(sim_log)
    schemas = {t: i.schema for t, i in src.topics().items()}
    with McapLogWriter(small, chunk_size=16_000) as w:
        for t, lt, m in src.messages():
            w.write(t, schemas[t], rc.message_dict(m), lt / 1e9, log_time_ns=lt)
    data = small.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    out = tmp_path / "out.mcap"
    assert run_main([str(cut), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "cut.mcap" in err and "the output is partial" in err
    got = McapLog(out).topics()
    assert 0 < got["/drow/tracks"].count < 80
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


def test_a_scan_whose_beams_and_angles_disagree_is_dropped_and_counted(sim_log, tmp_path, capsys,
                                                                      caplog):
    from drow_detect.data import ros_convert as rc
    from drow_detect.data.mcap_io import McapLogWriter
    src = McapLog(sim_log)
    schemas = {t: i.schema for t, i in src.topics().items()}
    bad = tmp_path / "lost_beams.mcap"
    n_scan = 0
    with McapLogWriter(bad) as w:
        for t, lt, m in src.messages():
            d = rc.message_dict(m)
            if t == "/scan":
                n_scan += 1
                if n_scan == 30:  # half its beams lost, its angles as before
                    d["ranges"] = d["ranges"][: len(d["ranges"]) // 2]
            w.write(t, schemas[t], d, lt / 1e9, log_time_ns=lt)
    out = tmp_path / "out.mcap"
    assert run_main([str(bad), "--out", str(out)]) == 0
    summary = capsys.readouterr().out
    assert "79 scans, 79 tracked" in summary and "'bad_scan': 1" in summary
    assert "/scan message at" in caplog.text and "450.0 beams, but ranges has 225" in caplog.text
    assert McapLog(out).topics()["/drow/tracks"].count == 79


def test_drow_run_refuses_to_write_over_its_input(sim_log, capsys):
    before = sim_log.read_bytes()
    assert run_main([str(sim_log), "--out", str(sim_log), "-q"]) == 2
    assert "is an input of this run" in capsys.readouterr().err
    assert sim_log.read_bytes() == before


def test_jsonl_and_out_must_differ_and_several_odometry_topics_need_a_choice(sim_log, tmp_path,
                                                                           capsys):
    out = tmp_path / "o.mcap"
    assert run_main([str(sim_log), "--out", str(out), "--jsonl", str(out), "-q"]) == 2
    assert "is also the output" in capsys.readouterr().err
    assert not out.exists()
    from drow_detect.data import ros_convert as rc
    from drow_detect.data.mcap_io import McapLogWriter
    two = tmp_path / "two_odom.mcap"
    src = McapLog(sim_log)
    schemas = {t: i.schema for t, i in src.topics().items()}
    with McapLogWriter(two) as w:
        for t, lt, m in src.messages():
            w.write(t, schemas[t], rc.message_dict(m), lt / 1e9, log_time_ns=lt)
            if t == "/odom":
                w.write("/odom_filtered", schemas[t], rc.message_dict(m), lt / 1e9,
                        log_time_ns=lt)
    assert run_main([str(two), "--out", str(tmp_path / "o2.mcap"), "-q"]) == 2
    assert "several Odometry topics" in capsys.readouterr().err


def test_plot_draws_the_tracks_over_the_map(sim_log, tmp_path, capsys):
    from fusion.plot import RunPicture
    png = tmp_path / "tracks.png"
    assert run_main([str(sim_log), "--out", str(tmp_path / "o.mcap"), "--plot", str(png),
                     "-q"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert run_main([str(sim_log), "--out", str(tmp_path / "o2.mcap"), "--plot",
                     str(tmp_path / "tracks.txt"), "-q"]) == 2
    assert "--plot writes an image" in capsys.readouterr().err
    assert not (tmp_path / "o2.mcap").exists()
    # the map: returns moved into odom with each scan's laser pose (checked by hand)
    from drow_detect.scan import Scan
    from fusion.pipeline import StepResult
    pic = RunPicture(map_every=1)
    scan = Scan(np.array([1.0, 1.0]), 0.0, np.pi / 2)  # returns at (1, 0) and (0, 1)
    pic.add(StepResult("/s", scan, (2.0, 3.0, np.pi / 2), [], [], []))
    assert np.allclose(pic.map_xy[0], [[2.0, 4.0], [1.0, 3.0]])
    # detections withheld as static structure are collected (odom) and drawn as crosses
    from drow_track.types import Detection as OdomDetection
    pic.add(StepResult("/s", scan, (2.0, 3.0, np.pi / 2), [], [], [],
                       (OdomDetection(5.0, 6.0, 0.9),)))
    assert pic.withheld == [(5.0, 6.0)]
    pic.draw(tmp_path / "withheld.png")
    assert (tmp_path / "withheld.png").stat().st_size > 0


def test_an_mcap_output_to_a_pipe_is_refused_before_anything_is_written(sim_log):
    """The MCAP writer asks its stream for positions, which a pipe cannot give: drow-run
    --out /dev/stdout into a pipe says so at once instead of failing after the whole run."""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", "import sys; from fusion.run_cli import main; "
                          "sys.exit(main(sys.argv[1:]))", str(sim_log), "--out", "/dev/stdout",
                          "-q"], capture_output=True, timeout=300)
    assert run.returncode == 2 and run.stdout == b""
    assert b"an MCAP log must be written to a file" in run.stderr


def test_an_mcap_output_appended_to_a_file_is_refused(sim_log, tmp_path):
    """`drow-run --out /dev/stdout >> f`: the writer's offsets would start at 0 while its bytes
    land after f's old contents, a corrupt log; refused, f kept as it was."""
    import subprocess
    import sys

    f = tmp_path / "old.mcap"
    f.write_bytes(b"not empty")
    with open(f, "ab") as fp:
        run = subprocess.run([sys.executable, "-c", "import sys; from fusion.run_cli import main; "
                              "sys.exit(main(sys.argv[1:]))", str(sim_log), "--out",
                              "/dev/stdout", "-q"], stdout=fp, stderr=subprocess.PIPE,
                             timeout=300)
    assert run.returncode == 2 and b"opened for appending" in run.stderr
    assert f.read_bytes() == b"not empty"
