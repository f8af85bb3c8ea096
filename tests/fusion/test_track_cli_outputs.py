"""drow-track never destroys an input, streams what it could read, and fails in one line."""

import os
from pathlib import Path

import pytest

from drow_track.io_jsonl import read_tracks, write_jsonl
from evaluation.scenarios import scenario
from fusion.track_cli import main, read_detections
from tests.track_input import detection_record

CLASSES = ("wheelchair", "walker", "person")


def _detections(path, seconds=3.0):
    sc = scenario("crossing", seed=0, duration=seconds)
    with open(path, "w") as f:
        for k, (t, dets) in enumerate(zip(sc.stamps, sc.scans)):
            write_jsonl(f, detection_record(k, float(t), dets))
    return len(sc.stamps)


def _last_error_line(capsys):
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    return err.splitlines()[-1]


def test_a_truncated_detections_file_gives_the_tracks_of_every_good_line(tmp_path, capsys):
    d = tmp_path / "d.jsonl"
    n = _detections(d)
    text = d.read_text()
    cut = tmp_path / "cut.jsonl"
    cut.write_text(text[: len(text) - 25])  # the last line loses its end
    out = tmp_path / "t.jsonl"
    assert main(["--detections", str(cut), "--out", str(out)]) == 2
    line = _last_error_line(capsys)
    assert f"cut.jsonl:{n}: not valid JSON" in line
    assert f"the output is partial: {n - 1} scans written to {out}" in line
    tracks = read_tracks(out)
    assert [r["seq"] for r in tracks] == list(range(n - 1))
    # the same tracks as a run on the good lines alone
    good = tmp_path / "good.jsonl"
    good.write_text("".join(text.splitlines(keepends=True)[: n - 1]))
    ref = tmp_path / "ref.jsonl"
    assert main(["--detections", str(good), "--out", str(ref)]) == 0
    assert out.read_text() == ref.read_text()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


@pytest.mark.parametrize("case", ["same", "other_path", "folder", "under_file", "plot_is_input",
                                  "plot_not_an_image", "plot_is_out"])
def test_bad_outputs_are_refused_before_anything_is_written(tmp_path, capsys, case):
    d = tmp_path / "d.jsonl"
    _detections(d, 1.0)
    before = d.read_bytes()
    out, plot = str(tmp_path / "t.jsonl"), None
    if case == "same":
        out = str(d)
    elif case == "other_path":
        out = str(tmp_path / ".." / tmp_path.name / "d.jsonl")
    elif case == "folder":
        out = str(tmp_path)
    elif case == "under_file":
        out = str(d / "t.jsonl")
    elif case == "plot_is_input":
        plot = str(d)
    elif case == "plot_not_an_image":
        plot = str(tmp_path / "t2.jsonl")
    else:
        plot = out.replace(".jsonl", ".png")
        out = plot
    argv = ["--detections", str(d), "--out", out] + (["--plot", plot] if plot else [])
    assert main(argv) == 2
    line = _last_error_line(capsys)
    expected = {"same": "is an input of this run", "other_path": "is an input of this run",
                "folder": "is a folder", "under_file": "is a file, not a folder",
                "plot_is_input": "is an input of this run",
                "plot_not_an_image": "--plot writes an image",
                "plot_is_out": "--plot and --out are the same file"}[case]
    assert line.startswith("drow-track: error: ") and expected in line
    assert d.read_bytes() == before
    assert not (tmp_path / "t.jsonl").exists() and not (tmp_path / "t2.jsonl").exists()


def test_binary_and_unwritable_give_one_line_errors(tmp_path, capsys):
    binary = tmp_path / "b.jsonl"
    binary.write_bytes(b'{"seq": 0, "stamp": 0.0, "detections": []}\n\xff\xfe\x00garbage\n')
    assert main(["--detections", str(binary), "--out", str(tmp_path / "t.jsonl")]) == 2
    assert "b.jsonl:2: not UTF-8 text" in _last_error_line(capsys)
    if os.path.exists("/dev/full"):
        d = tmp_path / "d.jsonl"
        _detections(d, 1.0)
        assert main(["--detections", str(d), "--out", "/dev/full"]) == 2
        assert _last_error_line(capsys) == "drow-track: error: /dev/full: No space left on device"
    assert main(["--detections", str(tmp_path / "none.jsonl"), "--out",
                 str(tmp_path / "t.jsonl")]) == 2
    assert "none.jsonl: no such detections file" in _last_error_line(capsys)


def test_a_class_without_probs_is_that_class(tmp_path):
    p = tmp_path / "d.jsonl"
    p.write_text('{"seq": 0, "stamp": 0.0, "frame_id": "odom", "detections": '
                 '[{"x": 1.0, "y": 2.0, "score": 0.9, "class": "person"}]}\n')
    det = read_detections(p, CLASSES)[0].detections[0]
    assert det.cls == "person" and det.probs == {"person": 1.0}
    lines = [f'{{"seq": {k}, "stamp": {0.1 * k}, "frame_id": "odom", "detections": '
             f'[{{"x": 1.0, "y": 2.0, "score": 0.9, "class": "person"}}]}}' for k in range(8)]
    p.write_text("\n".join(lines) + "\n")
    out = tmp_path / "t.jsonl"
    assert main(["--detections", str(p), "--out", str(out)]) == 0
    last = read_tracks(out)[-1]["tracks"]
    assert len(last) == 1 and last[0]["class"] == "person"


@pytest.mark.parametrize("to", ["pipe", "file", "append"])
def test_tracks_to_stdout_carry_no_summary_and_leave_dev_stdout_alone(tmp_path, to):
    """`--out /dev/stdout` into a pipe or redirected to a file: stdout holds the tracks lines
    only (the summary goes to stderr), and the output is written in place, never renamed over
    /dev/stdout (a link to the redirect's file)."""
    import json
    import subprocess
    import sys

    d = tmp_path / "d.jsonl"
    n = _detections(d, 1.0)
    # a regression must not rename a file over this machine's /dev/stdout: refuse any rename
    # into /dev in the child
    guard = ("import os, sys; _r = os.replace\n"
             "def _no_dev(a, b, **k):\n"
             "    if str(b).startswith('/dev'): raise RuntimeError(f'renamed over {b}')\n"
             "    return _r(a, b, **k)\n"
             "os.replace = _no_dev\n"
             "from fusion.track_cli import main; sys.exit(main(sys.argv[1:]))")
    cmd = [sys.executable, "-c", guard, "--detections", str(d), "--out", "/dev/stdout"]
    old = ""
    if to == "pipe":
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        text = run.stdout
    else:
        sink = tmp_path / "redirected.jsonl"
        old = "a line already there\n" if to == "append" else ""
        sink.write_text(old)
        with open(sink, "a" if to == "append" else "w") as fp:
            run = subprocess.run(cmd, stdout=fp, stderr=subprocess.PIPE, text=True, timeout=120)
        text = sink.read_text()
    assert run.returncode == 0, run.stderr
    assert text.startswith(old)  # `>>` keeps what the file held (no reopening for "w")
    lines = text[len(old):].splitlines()
    assert len(lines) == n and [json.loads(x)["seq"] for x in lines] == list(range(n))
    assert f"drow-track: {n} scans" in run.stderr
    assert os.path.islink("/dev/stdout")  # still the link to /proc/self/fd/1


def test_the_summary_goes_to_stderr_only_when_the_output_is_stdout(tmp_path):
    import sys

    from drow_detect.outputs import summary_stream, writes_in_place

    mine, other = tmp_path / "stdout.txt", tmp_path / "out.jsonl"
    mine.write_text("")
    other.write_text("")
    with open(mine, "w") as fp:
        assert summary_stream(mine, stdout=fp) is sys.stderr
        assert summary_stream(None, other, mine, stdout=fp) is sys.stderr
        assert summary_stream(other, tmp_path / "missing", stdout=fp) is fp
    assert writes_in_place("/dev/stdout") and writes_in_place("/proc/self/fd/1")
    assert writes_in_place(os.devnull) and not writes_in_place(other)
    assert not writes_in_place(tmp_path / "new.jsonl")


def test_dev_shm_files_are_renamed_into_place_and_typos_under_dev_refused(tmp_path):
    """Only descriptor links and existing devices are written in place: a regular file in a
    folder under /dev (/dev/shm, a tmpfs) keeps the rename's promise that a failed run leaves
    the old file as it was, and a new name right under /dev is refused, not created there."""
    from drow_detect.outputs import OutputError, atomic_output, writes_in_place

    shm = Path("/dev/shm")
    if not shm.is_dir() or not os.access(shm, os.W_OK):
        pytest.skip("this machine has no writable /dev/shm")
    f = shm / f"drow_outputs_test_{os.getpid()}.jsonl"
    try:
        f.write_text("the old contents\n")
        assert not writes_in_place(f)
        with pytest.raises(KeyboardInterrupt):
            with atomic_output(f) as fp:
                fp.write("half a new file")
                raise KeyboardInterrupt
        assert f.read_text() == "the old contents\n"
    finally:
        f.unlink(missing_ok=True)
    typo = Path(f"/dev/stdot_drow_{os.getpid()}")
    with pytest.raises(OutputError, match="no such device"):
        with atomic_output(typo):
            pass
    assert not typo.exists()
    assert writes_in_place("/dev/fd/1") and writes_in_place("/dev/stderr")


def test_a_summary_stays_on_a_stdout_sent_to_dev_null():
    """`drow-track --out /dev/null > /dev/null`: the user silenced stdout, the summary too."""
    from drow_detect.outputs import summary_stream

    with open(os.devnull, "w") as fp:
        assert summary_stream(os.devnull, stdout=fp) is fp


@pytest.mark.parametrize("how", ["append", "after_data"])
def test_an_in_place_output_that_would_not_start_a_file_is_refused(tmp_path, how):
    """An MCAP log records byte offsets from its first byte: written in place to a descriptor
    opened for appending, or positioned after data, it would be corrupt."""
    from drow_detect.outputs import OutputError, refuse_appending

    f = tmp_path / "log.mcap"
    f.write_bytes(b"old")
    with open(f, "ab" if how == "append" else "r+b") as fp:
        if how == "after_data":
            fp.seek(3)
        with pytest.raises(OutputError, match="log.mcap: opened for appending or already"):
            refuse_appending(fp, f, "an MCAP log")
    new = tmp_path / "new.mcap"
    with open(new, "wb") as fp:
        refuse_appending(fp, new, "an MCAP log")  # a new file: fine
    with open(os.devnull, "wb") as fp:
        refuse_appending(fp, os.devnull, "an MCAP log")  # a device: fine
