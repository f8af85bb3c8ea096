"""Lines of a text file, checked as UTF-8 one line at a time, so that a binary or corrupt file
is an error naming the file and the line, and every line before it was delivered first."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path


def text_lines(path: Path, error: Callable[[str], Exception], what: str = ""
               ) -> Iterator[tuple[int, str]]:
    """(line number, line as read, newline included) of every line of `path`; a line that is
    not UTF-8 raises ``error("PATH:LINE: WHATnot UTF-8 text (a binary or corrupt file)")``."""
    with path.open("rb") as f:
        for lineno, raw in enumerate(f, start=1):
            try:
                yield lineno, raw.decode("utf-8")
            except UnicodeDecodeError:
                raise error(f"{path}:{lineno}: {what}not UTF-8 text (a binary or corrupt "
                            f"file)") from None
