"""`drow-sim` end to end: DROW split folder, MCAP log, PNG."""

import json

import numpy as np
import pytest

from drow_detect.scan import DROW_NO_RETURN
from evaluation.sim.cli import main


def test_drow_format_layout(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--split", "val", "--scans", "130", "--seed", "4",
                 "--quiet"]) == 0
    split = tmp_path / "val"
    stem = "sim-val-4-0"
    for suffix in (".bag.csv", ".bag.wc", ".bag.wa", ".bag.wp", ".bag.odom2", ".bag.gt.jsonl"):
        assert (split / f"{stem}{suffix}").is_file(), suffix
    rows = [line.split(",") for line in (split / f"{stem}.bag.csv").read_text().splitlines()]
    assert len(rows) == 130 and all(len(r) == 452 for r in rows)
    seqs = [int(r[0]) for r in rows]
    assert seqs == list(range(seqs[0], seqs[0] + 130))
    ranges = np.array([[float(v) for v in r[2:]] for r in rows])
    assert ranges.max() == pytest.approx(DROW_NO_RETURN)  # no-return written as 29.96
    assert 0.0 < ranges.min() and np.median(ranges) < 20.0
    wc = (split / f"{stem}.bag.wc").read_text().splitlines()
    wa = (split / f"{stem}.bag.wa").read_text().splitlines()
    wp = (split / f"{stem}.bag.wp").read_text().splitlines()
    ann_seqs = [int(line.split(",", 1)[0]) for line in wc]
    assert ann_seqs == [seqs[i] for i in range(0, 100, 5)]  # 20 of batch 0; batch 1 not annotated
    assert [int(x.split(",", 1)[0]) for x in wa] == ann_seqs == [int(x.split(",", 1)[0]) for x in wp]
    for line in wc + wa + wp:
        for r, phi in json.loads(line.split(",", 1)[1]):
            assert 0 < r < 30 and abs(phi) <= np.radians(112.5)
    gt = [json.loads(x) for x in (split / f"{stem}.bag.gt.jsonl").read_text().splitlines()]
    assert len(gt) == 130 and [g["seq"] for g in gt] == seqs
    assert all(set(g) in ({"seq", "t", "objects"}, {"seq", "t", "objects", "unlabelled"})
               for g in gt)
    objs = [o for g in gt for o in g["objects"]]
    assert objs and set(objs[0]) == {"id", "class", "x", "y", "vx", "vy", "returns"}
    # labelled objects have at least min_returns (5) returns, unlabelled ones in view fewer
    assert min(o["returns"] for o in objs) >= 5
    hidden = [o for g in gt for o in g.get("unlabelled", [])]
    assert hidden and max(o["returns"] for o in hidden) < 5
    # annotated scans: the annotation files list exactly the ground-truth objects
    by_seq = {g["seq"]: g for g in gt}
    for a, b, c in zip(wc, wa, wp):
        seq = int(a.split(",", 1)[0])
        n = sum(len(json.loads(x.split(",", 1)[1])) for x in (a, b, c))
        assert n == len(by_seq[seq]["objects"])
    odom = [line.split(",") for line in (split / f"{stem}.bag.odom2").read_text().splitlines()]
    assert len(odom) == 130 and all(len(r) == 5 for r in odom)
    assert "130 scans" in capsys.readouterr().out


def test_deterministic_output(tmp_path):
    for d in ("a", "b"):
        assert main(["--out", str(tmp_path / d), "--split", "test", "--scans", "40", "--seed", "9",
                     "--quiet"]) == 0
    for suffix in (".bag.csv", ".bag.gt.jsonl", ".bag.odom2", ".bag.wc"):
        name = f"test/sim-test-9-0{suffix}"
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_plot_writes_png(tmp_path):
    assert main(["--out", str(tmp_path), "--split", "train", "--scans", "30", "--seed", "1",
                 "--plot", "--quiet"]) == 0
    png = tmp_path / "train" / "sim-train-1-0.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    # nothing is cut at the figure edge (the left panel's title used to run off the top)
    import matplotlib.image

    grey = matplotlib.image.imread(png)[..., :3].mean(axis=2)
    ink = grey < 0.98
    assert not ink[:8].any() and not ink[-8:].any() and not ink[:, :8].any() and not ink[:, -8:].any()


def test_mcap_format(tmp_path):
    from drow_detect.data.mcap_io import McapLog

    assert main(["--out", str(tmp_path), "--split", "train", "--scans", "25", "--seed", "2",
                 "--format", "mcap", "--quiet"]) == 0
    log = McapLog(tmp_path / "train" / "sim-train-2-0.mcap")
    scans = list(log.scans("/scan"))
    assert len(scans) == 25 and scans[0].n_beams == 450
    assert np.isinf(scans[0].ranges[~scans[0].valid]).all()
    assert len(list(log.ground_truth())) == 25
    assert set(log.topics()) >= {"/scan", "/odom", "/tf", "/tf_static"}


def test_batch_every_annotates_more_batches(tmp_path, capsys):
    """--batch-every 1 annotates every 5th scan of every batch (training data); default every 4th."""
    assert main(["--out", str(tmp_path), "--split", "train", "--scans", "230", "--seed", "3",
                 "--quiet", "--batch-every", "1"]) == 0
    wc = (tmp_path / "train" / "sim-train-3-0.bag.wc").read_text().splitlines()
    csv = (tmp_path / "train" / "sim-train-3-0.bag.csv").read_text().splitlines()
    seqs = [int(r.split(",", 1)[0]) for r in csv]
    assert [int(x.split(",", 1)[0]) for x in wc] == seqs[::5]  # batches 0, 1 and 2 alike
    assert "230 scans, 46 annotated" in capsys.readouterr().out
    assert main(["--out", str(tmp_path), "--split", "train", "--scans", "5", "--seed", "3",
                 "--batch-every", "0"]) == 2
    assert "--batch-every" in capsys.readouterr().err


def test_bad_arguments(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--split", "train", "--scans", "0", "--seed", "1"]) == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("sensor: {beams: 3}\n")
    assert main(["--out", str(tmp_path), "--split", "train", "--scans", "5", "--seed", "1",
                 "--config", str(bad)]) == 2
    assert "sensor.beams" in capsys.readouterr().err
