"""Reading OBJ and MTL text: lines with their numbers, tolerant of legacy files.

Both formats are line based: a keyword, then arguments separated by white space;
``#`` starts a comment and a ``\\`` at the end of a line continues it. Legacy
exporters write CRLF line endings and bytes in a local code page: every such
line is read (CRLF as LF, a line that is not UTF-8 as Latin-1) and reported once
through ``warn`` with ``FILE:LINE``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

Warn = Callable[[str], None]


@dataclass(frozen=True)
class Statement:
    """One statement: ``keyword args...`` read at ``file:line``."""

    keyword: str
    args: tuple[str, ...]
    file: str
    line: int

    @property
    def at(self) -> str:
        return f"{self.file}:{self.line}"

    @property
    def text(self) -> str:
        return " ".join((self.keyword, *self.args))

    def record(self) -> dict:
        """What materials.json keeps of a statement read."""
        return {"statement": self.text, "at": self.at}


def statements(path: Path, warn: Warn) -> Iterator[Statement]:
    """The statements of ``path`` in order (comments and blank lines dropped).

    Raises OSError when the file cannot be read."""
    data = path.read_bytes()
    name = path.name
    crlf = data.find(b"\r\n")
    if crlf >= 0:
        first = data.count(b"\n", 0, crlf) + 1
        warn(f"{name}:{first}: CRLF line endings; read as LF")
    pending: list[str] = []
    start = 0
    for number, raw in enumerate(data.replace(b"\r\n", b"\n").replace(b"\r", b"\n").split(b"\n"),
                                 start=1):
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError:
            line = raw.decode("latin-1")
            warn(f"{name}:{number}: bytes that are not UTF-8; read as Latin-1")
        line = line.split("#", 1)[0].rstrip()
        if line.endswith("\\"):  # a continued line: the statement goes on on the next one
            pending.append(line[:-1])
            start = start or number
            continue
        if pending:
            line, number_of_statement = " ".join([*pending, line]), start
            pending, start = [], 0
        else:
            number_of_statement = number
        tokens = line.split()
        if tokens:
            yield Statement(tokens[0], tuple(tokens[1:]), name, number_of_statement)


def numbers(stmt: Statement, count: int | tuple[int, int], warn: Warn, *,
            minimum: float | None = 0.0) -> list[float] | None:
    """The statement's arguments as ``count`` finite numbers (``(lo, hi)``: between lo
    and hi of them), each >= ``minimum``; None, with a warning naming FILE:LINE, when
    they are not."""
    lo, hi = (count, count) if isinstance(count, int) else count
    args = stmt.args
    if args and args[0] in ("spectral", "xyz"):
        warn(f"{stmt.at}: {stmt.keyword} {args[0]} (a spectral or CIE XYZ colour) is not "
             "supported; statement ignored")
        return None
    if not lo <= len(args) <= hi:
        want = str(lo) if lo == hi else f"{lo} to {hi}"
        warn(f"{stmt.at}: malformed {stmt.keyword!r}: expected {want} numbers, got "
             f"{len(args)}; statement ignored")
        return None
    try:
        values = [float(a) for a in args]
    except ValueError:
        warn(f"{stmt.at}: malformed {stmt.keyword!r}: {' '.join(args)!r} is not a number; "
             "statement ignored")
        return None
    if any(v != v or v in (float("inf"), float("-inf")) for v in values):
        warn(f"{stmt.at}: {stmt.keyword} {' '.join(args)}: not finite; statement ignored")
        return None
    if minimum is not None and any(v < minimum for v in values):
        warn(f"{stmt.at}: {stmt.keyword} {' '.join(args)}: negative; clamped to {minimum:g}")
        values = [max(v, minimum) for v in values]
    return values
