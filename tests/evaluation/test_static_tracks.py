"""drow-eval static-tracks: confirmed tracks that never move, per minute."""

import json

import pytest

from evaluation.cli import main
from evaluation.static_tracks import static_tracks


def _rec(stamp, tracks):
    return {"seq": 0, "stamp": stamp, "frame_id": "odom", "tracks": [
        {"id": i, "x": x, "y": y, "status": st, "class": c} for i, x, y, st, c in tracks]}


RECORDS = [  # 60 s: track 1 sits still (jitter 0.1 m), 2 walks away, 3 tentative only
    _rec(0.0, [(1, 1.0, 1.0, "confirmed", "person"), (2, 0.0, 0.0, "confirmed", "person"),
               (3, 5.0, 5.0, "tentative", "walker")]),
    _rec(30.0, [(1, 1.1, 1.0, "coasting", "walker"), (2, 0.2, 0.0, "confirmed", "person")]),
    _rec(60.0, [(1, 1.0, 0.9, "confirmed", "walker"), (2, 0.5, 0.0, "confirmed", "person")]),
]


def test_a_track_that_never_moves_is_static_and_counted_per_minute():
    r = static_tracks(RECORDS, 0.3)
    assert (r.tracks, r.static, r.duration_s) == (2, 1, 60.0)
    assert r.static_per_min == pytest.approx(1.0)
    assert r.by_class == {"walker": 1}            # its last reported class
    assert r.tracks_per_min == pytest.approx(2.0)
    assert r.reported_per_update == pytest.approx(6 / 3)  # the tentative track is not reported
    assert static_tracks(RECORDS, 0.6).static == 2  # track 2 moved 0.5 m
    with pytest.raises(ValueError, match="max_move_m"):
        static_tracks(RECORDS, 0.0)


def test_the_command_reads_a_tracks_file_and_writes_json(tmp_path, capsys):
    f = tmp_path / "t.jsonl"
    f.write_text("".join(json.dumps(r) + "\n" for r in RECORDS))
    out = tmp_path / "s.json"
    assert main(["static-tracks", "--tracks", str(f), "--out", str(out)]) == 0
    got = json.loads(out.read_text())
    assert got["static_tracks_per_min"] == pytest.approx(1.0)
    assert got["reported_tracks_per_update"] == pytest.approx(2.0)
    assert "1 of 2 confirmed tracks" in capsys.readouterr().out
    assert main(["static-tracks", "--tracks", str(f), "--out", str(f)]) == 2  # its input
    f.write_text("{not json\n")
    assert main(["static-tracks", "--tracks", str(f)]) == 2
    assert "t.jsonl:1" in capsys.readouterr().err


@pytest.mark.parametrize("change, words", [
    (lambda r: r["tracks"][0].update(x=None), "tracks[0].x must be a finite number"),
    (lambda r: r["tracks"][0].update(y=float("nan")), "tracks[0].y must be a finite number"),
    (lambda r: r["tracks"][0].update(x=10 ** 400), "tracks[0].x must be a finite number, got "
                                                   "an integer of 401 digits"),
    (lambda r: r["tracks"][0].pop("status"), "tracks[0].status must be one of"),
    (lambda r: r["tracks"][1].update(id="2"), "tracks[1].id must be an integer"),
    (lambda r: r.update(stamp="soon"), "'stamp' must be a finite number"),
])
def test_the_command_names_the_line_and_field_of_a_bad_track(tmp_path, capsys, change, words):
    recs = json.loads(json.dumps(RECORDS))
    change(recs[1])
    f = tmp_path / "t.jsonl"
    f.write_text("".join(json.dumps(r) + "\n" for r in recs))
    assert main(["static-tracks", "--tracks", str(f)]) == 2
    err = capsys.readouterr().err
    assert "t.jsonl:2" in err and words in err


def test_an_empty_tracks_file_is_an_error_not_nan(tmp_path, capsys):
    f = tmp_path / "t.jsonl"
    f.write_text("")
    assert main(["static-tracks", "--tracks", str(f)]) == 2
    assert "no tracks lines" in capsys.readouterr().err
