"""Outputs that never destroy an input: checked before the run, written beside, renamed into place.

Every command of the project writes its files this way (issue 12's rules):

- an output that is one of the run's inputs (the same file, by any path) is refused before anything
  is read, as is an output that is an existing folder (where a file is wanted), a file (where a
  folder is wanted), or a path under a file;
- a file is written to a hidden temporary file in its own folder and renamed over the target only
  at the end, so a crash or a full disk leaves the old file as it was. When a *bad input* ends the
  run early (a `ValueError` or `RuntimeError` from a reader), what was written is still renamed
  into place and the caller says the output is partial; any other failure removes the
  temporary file;
- an existing non-regular target (a device such as ``/dev/null``, a pipe) and a descriptor link
  (``/dev/stdout``, ``/dev/stderr``, ``/dev/fd/N``, anything under ``/proc``: ``--out
  /dev/stdout`` with stdout sent to a file is a link to a regular file) are written directly:
  they cannot be replaced by renaming, and must not be. This process's own stdout or stderr is
  written through its descriptor, so a shell's ``>>`` keeps the file's contents. A new name
  right under ``/dev`` (a typo such as ``/dev/stdot``) is refused; ``/dev/shm`` is a folder like
  any other;
- a command's closing summary goes to stderr when its output is the command's own stdout
  (`summary_stream`), so that ``--out /dev/stdout | ...`` carries nothing but the output.

Every command uses it, `drow-track` too since it moved to `fusion` (`drow_track`, which
cannot import this package, writes no files).
"""

from __future__ import annotations

import os
import secrets
import stat
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

PARTIAL_ERRORS: tuple[type[BaseException], ...] = (ValueError, RuntimeError)
"""Errors of bad input: what was written before them is kept (renamed into place)."""


class OutputError(ValueError):
    """An output path that cannot or must not be written; the message names it."""


def _input_files(inputs: Iterable[Path | str | None]) -> list[Path]:
    """The existing files among `inputs`, folders expanded to every file under them."""
    files: list[Path] = []
    for p in inputs:
        if p is None:
            continue
        p = Path(p)
        if p.is_dir():
            files.extend(f for f in p.rglob("*") if f.is_file())
        elif p.exists():
            files.append(p)
    return files


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def _check_parents(out: Path) -> None:
    for parent in out.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{out}: cannot be created, {parent} is a file, not a folder")
            return


def check_distinct(outputs: Iterable[Path | str | None]) -> None:
    """Refuse two outputs of one run that are the same file (by any path, existing or not)."""
    seen: dict[Path, Path] = {}
    for p in outputs:
        if p is None:
            continue
        key = Path(p).resolve()
        if key in seen:
            raise OutputError(f"{p}: is also the output {seen[key]} of this run; give each "
                              f"output its own path")
        seen[key] = Path(p)


def check_output_file(out: Path | str, inputs: Iterable[Path | str | None] = ()) -> Path:
    """Refuse an output file that is an input, an existing folder, or lies under a file."""
    out = Path(out)
    if out.is_dir():
        raise OutputError(f"{out}: is a folder; give the path of the file to write")
    _check_parents(out)
    if out.exists():
        for f in _input_files(inputs):
            if _same_file(out, f):
                raise OutputError(f"{out}: is an input of this run ({f}); refusing to write "
                                  f"over it, choose another output path")
    return out


def check_output_folder(out: Path | str, inputs: Iterable[Path | str | None] = ()) -> Path:
    """Refuse an output folder that is an existing file, lies under a file, is an input folder,
    or holds one of the run's inputs (files written into it could replace them)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: is a file; give the path of a folder to write into")
    _check_parents(out)
    root = out.resolve()
    for p in inputs:
        if p is None:
            continue
        q = Path(p).resolve()
        if q == root or root in q.parents:
            raise OutputError(f"{out}: holds an input of this run ({p}); refusing to write "
                              f"into it, choose another output folder")
    return out


def prepare_output_folder(out: Path | str, inputs: Iterable[Path | str | None] = ()) -> Path:
    """`check_output_folder`, then create it (an `OutputError` naming it if that fails)."""
    out = check_output_folder(out, inputs)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the output folder: {exc.strerror}") from None
    return out


def _descriptor_link(out: Path | str) -> bool:
    """Whether `out`, as written (links not followed), names a file descriptor: /dev/stdout,
    /dev/stderr, /dev/fd/N or a path under /proc (/proc/self/fd/N)."""
    a = os.path.abspath(out)
    return (a in ("/dev/stdout", "/dev/stderr") or a.startswith("/dev/fd/")
            or a.startswith("/proc/"))


def writes_in_place(out: Path | str) -> bool:
    """Whether `out` is written directly rather than renamed into place: a descriptor link
    (`_descriptor_link`), or an existing device, pipe or socket."""
    out = Path(out)
    if _descriptor_link(out):
        return True
    try:
        return not stat.S_ISREG(out.stat().st_mode)
    except OSError:  # not there (yet): a new file
        return False


def _on_fd(out: Path | str | None, fd: int) -> bool:
    """Whether `out` is the file open on descriptor `fd` (same device and inode)."""
    if out is None:
        return False
    try:
        st, mine = os.stat(out), os.fstat(fd)
    except (OSError, ValueError):
        return False
    return (st.st_dev, st.st_ino) == (mine.st_dev, mine.st_ino)


def _standard_fd(out: Path | str) -> int | None:
    """1 or 2 if `out` is the file behind this process's stdout or stderr, else None."""
    return next((fd for fd in (1, 2) if _on_fd(out, fd)), None)


def summary_stream(*outs: Path | str | None, stdout: IO | None = None) -> IO:
    """Where a command prints its closing summary: stderr if one of `outs` is the file behind
    `stdout` (default `sys.stdout`; `--out /dev/stdout`, piped or redirected), else stdout.
    A stdout sent to /dev/null stays where the user sent it."""
    stdout = sys.stdout if stdout is None else stdout
    try:
        fd = stdout.fileno()
    except (AttributeError, OSError, ValueError):  # a captured or closed stdout: no file
        return stdout
    if _on_fd(os.devnull, fd):
        return stdout
    return sys.stderr if any(_on_fd(out, fd) for out in outs) else stdout


def refuse_appending(fp: IO, out: Path | str, what: str) -> None:
    """An `OutputError` naming `out` where `fp` (written in place) would not start a new file:
    opened for appending (a shell's ``>>``) or already holding data. A format that records byte
    offsets (an MCAP log) must begin at byte 0 of its file."""
    import fcntl

    try:
        appending = bool(fcntl.fcntl(fp.fileno(), fcntl.F_GETFL) & os.O_APPEND)
        size = os.fstat(fp.fileno()).st_size
        at = fp.tell()
    except (OSError, ValueError):
        return
    if appending or at != 0 or (size > 0 and stat.S_ISREG(os.fstat(fp.fileno()).st_mode)):
        raise OutputError(f"{out}: opened for appending or already holding {size} bytes; "
                          f"{what} must start a file of its own (use > instead of >>, or "
                          f"give a file name)")


@contextmanager
def atomic_output(out: Path | str, inputs: Iterable[Path | str | None] = (),
                  mode: str = "w") -> Iterator[IO]:
    """Open `out` for writing through a temporary file in its folder (see the module doc)."""
    out = check_output_file(out, inputs)
    if (Path(os.path.abspath(out)).parent == Path("/dev") and not out.exists()
            and not _descriptor_link(out)):
        raise OutputError(f"{out}: no such device; /dev holds devices, not output files")
    if writes_in_place(out):  # a device or a pipe: written in place
        fd = _standard_fd(out)
        # this process's own stdout/stderr: through its descriptor, keeping the shell's append
        # mode and position (reopening /proc/self/fd/1 for "w" would empty a `>>` file)
        with (os.fdopen(os.dup(fd), mode) if fd is not None else open(out, mode)) as fp:
            yield fp
        return
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.{secrets.token_hex(4)}.partial")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise OutputError(f"{out}: cannot be written: {exc.strerror}") from None
    fp = os.fdopen(fd, mode)
    keep = False
    try:
        try:
            yield fp
            keep = True
        except PARTIAL_ERRORS as exc:
            # a bad input after some output: keep it; an output or config problem, or a bad
            # input before anything was written, must not replace an old file with nothing
            keep = not isinstance(exc, OutputError) and fp.tell() > 0
            raise
        finally:
            fp.close()
            if keep:
                os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)  # gone already when it was renamed into place


def one_line(exc: BaseException) -> str:
    """An error's first line: command-line errors are one line."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def os_error(exc: OSError, path: Path | str | None = None) -> str:
    """An OSError as 'PATH: reason' (the file it names, else `path`: the output being written)."""
    name = exc.filename if exc.filename is not None else path
    if exc.strerror and name is not None:
        return f"{name}: {exc.strerror}"
    return one_line(exc)


def report_errors(prog: str, body: Callable[[], int], path: Path | str | None = None) -> int:
    """Run a command's `body`; bad input (ValueError, RuntimeError: a format, config, data or
    output error) or an OSError (named by its file, else `path`) becomes one line
    'PROG: error: ...' on stderr and exit status 2, the same for every command."""
    try:
        return body()
    except (ValueError, RuntimeError) as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
    except OSError as exc:
        print(f"{prog}: error: {os_error(exc, path)}", file=sys.stderr)
    return 2
