"""The output rules every command follows (drow_detect.outputs), and the commands that use them."""

import os

import pytest

from drow_detect.outputs import (OutputError, atomic_output, check_output_file,
                                 check_output_folder, os_error)


def test_an_output_equal_to_an_input_by_any_path_is_refused(tmp_path):
    f = tmp_path / "in.txt"
    f.write_text("precious\n")
    (tmp_path / "sub").mkdir()
    link = tmp_path / "link.txt"
    link.symlink_to(f)
    for out in (f, tmp_path / "sub" / ".." / "in.txt", link):
        with pytest.raises(OutputError, match="is an input of this run"):
            check_output_file(out, [f])
    with pytest.raises(OutputError, match="is an input of this run"):
        check_output_file(f, [tmp_path])  # an input folder: every file under it
    assert f.read_text() == "precious\n"
    assert check_output_file(tmp_path / "new.txt", [f]) == tmp_path / "new.txt"


def test_folders_files_and_paths_under_files(tmp_path):
    f = tmp_path / "a.txt"
    f.write_text("x")
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path)
    with pytest.raises(OutputError, match=r"a.txt is a file, not a folder"):
        check_output_file(f / "deeper" / "b.txt")
    with pytest.raises(OutputError, match="is a file; give the path of a folder"):
        check_output_folder(f)
    with pytest.raises(OutputError, match="holds an input of this run"):
        check_output_folder(tmp_path, [f])
    with pytest.raises(OutputError, match="holds an input of this run"):
        check_output_folder(tmp_path, [tmp_path])
    assert check_output_folder(tmp_path / "new", [f]) == tmp_path / "new"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    out = tmp_path / "out.txt"
    out.write_text("old\n")
    with pytest.raises(KeyboardInterrupt):
        with atomic_output(out) as fp:
            fp.write("half")
            raise KeyboardInterrupt
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_a_bad_input_keeps_what_was_written(tmp_path):
    out = tmp_path / "out.txt"
    out.write_text("old\n")
    with pytest.raises(ValueError, match="bad line"):
        with atomic_output(out) as fp:
            fp.write("line 1\n")
            raise ValueError("bad line")
    assert out.read_text() == "line 1\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_the_written_file_has_the_usual_permissions(tmp_path):
    out = tmp_path / "out.txt"
    with atomic_output(out) as fp:
        fp.write("x\n")
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_device_is_written_in_place_and_never_replaced():
    with atomic_output(os.devnull) as fp:
        fp.write("nothing\n")
    assert not os.path.isfile(os.devnull)  # still the device


def test_os_errors_name_the_path():
    assert os_error(FileNotFoundError(2, "No such file or directory", "/x/y")) == \
        "/x/y: No such file or directory"
    assert os_error(OSError(28, "No space left on device"), "/dev/full") == \
        "/dev/full: No space left on device"


def _rc_and_error(main, argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    return rc, err.splitlines()[-1] if err else ""


def test_every_other_command_refuses_an_output_that_is_an_input(tmp_path, capsys):
    """drow-eval (and its subcommands), drow-train and drow-sim, before any work is done."""
    from drow_detect.train_cli import main as train_main
    from evaluation.cli import main as eval_main
    from evaluation.sim.cli import main as sim_main

    data = tmp_path / "log.mcap"
    data.write_bytes(b"not looked at")
    model = tmp_path / "m.pt"
    model.write_bytes(b"not looked at either")
    config = tmp_path / "train.yaml"
    config.write_text("epochs: 1\n")
    before = {p: p.read_bytes() for p in (data, model, config)}
    cases = [
        (eval_main, ["--data", str(data), "--out", str(tmp_path)], "holds an input"),
        (eval_main, ["--data", str(data), "--out", str(data)], "is a file"),
        (eval_main, ["tune", "--model", str(model), "--data", str(data), "--out", str(model)],
         "is an input of this run"),
        (eval_main, ["calibrate", "--model", str(model), "--data", str(data), "--out",
                     str(model)], "is an input of this run"),
        (eval_main, ["negatives", "--data", str(data), "--out", str(tmp_path)], "holds an input"),
        (eval_main, ["visibility", "--model", str(model), "--split", "test", "--seed", "0",
                     "--scans", "1", "--out", str(tmp_path)], "holds an input"),
        (eval_main, ["realstats", "--real", str(data), "--out", str(tmp_path)], "holds an input"),
        (train_main, ["--config", str(config), "--out", str(tmp_path)], "holds an input"),
        (sim_main, ["--out", str(data), "--split", "test", "--scans", "1", "--seed", "0"],
         "is a file, not a folder"),
    ]
    for main, argv, expected in cases:
        rc, line = _rc_and_error(main, argv, capsys)
        assert rc == 2 and expected in line, (argv, line)
    assert {p: p.read_bytes() for p in before} == before


def test_a_bad_input_before_any_output_keeps_the_old_file(tmp_path):
    out = tmp_path / "out.txt"
    out.write_text("old\n")
    with pytest.raises(ValueError):
        with atomic_output(out):
            raise ValueError("the input is unreadable from its first byte")
    with pytest.raises(OutputError):
        with atomic_output(out) as fp:
            fp.write("new\n")
            raise OutputError("another output cannot be written")
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_two_outputs_of_one_run_must_differ_even_before_they_exist(tmp_path):
    from drow_detect.outputs import check_distinct
    check_distinct([tmp_path / "a.mcap", tmp_path / "a.jsonl", None])
    with pytest.raises(OutputError, match="is also the output"):
        check_distinct([tmp_path / "a.mcap", tmp_path / "sub" / ".." / "a.mcap"])
