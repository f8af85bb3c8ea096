"""Output files that never destroy an input (drow_track's side of `drow_detect.outputs`).

DESIGN.md's import rule keeps drow_track from importing drow_detect, so the tracker's command
has this copy of the file-output rules: an output that is one of the inputs (by any path), an
existing folder, or a path under a file is refused before anything is read; a file is written to
a hidden temporary file beside it and renamed into place when done, also when a bad input line
ends the run early (then the caller says the output is partial); a failure to write removes the
temporary file and leaves any old output as it was. A device or pipe is written in place.
"""

from __future__ import annotations

import os
import secrets
import stat
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO


class OutputError(ValueError):
    """An output path that cannot or must not be written; the message names it."""


def check_output(out: Path | str, inputs: Iterable[Path | str | None] = ()) -> Path:
    """Refuse an output file that is an input, an existing folder, or lies under a file."""
    out = Path(out)
    if out.is_dir():
        raise OutputError(f"{out}: is a folder; give the path of the file to write")
    parent = next((p for p in out.absolute().parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise OutputError(f"{out}: cannot be created, {parent} is a file, not a folder")
    for p in inputs:
        if p is not None and out.exists() and Path(p).exists() and os.path.samefile(out, p):
            raise OutputError(f"{out}: is an input of this run ({p}); refusing to write over "
                              f"it, choose another output path")
    return out


@contextmanager
def replacing_output(out: Path | str, inputs: Iterable[Path | str | None] = (),
                     partial_on: tuple[type[BaseException], ...] = (ValueError,)
                     ) -> Iterator[IO[str]]:
    """A text file for `out`, renamed into place at the end (see the module doc); an exception
    of `partial_on` keeps what was written."""
    out = check_output(out, inputs)
    if out.exists() and not stat.S_ISREG(out.stat().st_mode):
        with open(out, "w") as fp:
            yield fp
        return
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.{secrets.token_hex(4)}.partial")
        fp = os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), "w")
    except OSError as exc:
        raise OutputError(f"{out}: cannot be written: {exc.strerror}") from None
    keep = False
    try:
        try:
            yield fp
            keep = True
        except partial_on as exc:  # keep what a bad input left, never an empty file
            keep = not isinstance(exc, OutputError) and fp.tell() > 0
            raise
        finally:
            fp.close()
            if keep:
                os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)  # gone already when it was renamed into place
