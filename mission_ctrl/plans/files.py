"""Plan files as text: the error every reader raises, UTF-8 reading, strict JSON, whole writes.

Every format module reads and writes through these, so that a file is either written whole
or not at all, and a file that does not read cleanly is one :class:`PlanFormatError` naming
the file, the place and the problem.
"""

from __future__ import annotations

import json
import os
import re
import secrets
from pathlib import Path
from typing import Any

from ..config import UsageError


class PlanFormatError(ValueError):
    """A plan file that did not read cleanly: one line naming the file, the place and the problem."""

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where}: {problem}" if where else f"{source}: {problem}")


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write a file whole or not at all: a temporary file beside it, renamed into place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    try:
        with open(tmp, "xb") as f:  # "x": mode from the umask, never clobbers
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """:func:`write_bytes_atomic` of UTF-8 text, written as it is (no newline translation)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def read_text(path: str | os.PathLike) -> str:
    """A file's UTF-8 text; undecodable bytes are a PlanFormatError."""
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise PlanFormatError(str(path), f"byte {e.start}", "not UTF-8 text") from None


MAX_JSON_DEPTH = 64  # arrays and objects inside each other; a .plan or GeoJSON file needs < 10
_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def json_depth_problem(text: str) -> str | None:
    """Why ``text`` nests too deep to be read safely (None if it does not)."""
    depth = 0
    for m in _JSON_TOKEN.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > MAX_JSON_DEPTH:
                return f"JSON nested more than {MAX_JSON_DEPTH} levels deep"
        elif c in "]}":
            depth -= 1
    return None


def loads_json(text: str, source: str) -> Any:
    """Strict JSON (NaN and Infinity refused, nesting bounded by MAX_JSON_DEPTH);
    PlanFormatError naming ``source`` and the place."""
    def no_constants(name: str) -> None:
        raise ValueError(f"{name} is not valid JSON")
    problem = json_depth_problem(text)
    if problem:
        raise PlanFormatError(source, "", problem)
    try:
        return json.loads(text, parse_constant=no_constants)
    except RecursionError:
        raise PlanFormatError(source, "", "JSON nested too deep") from None
    except json.JSONDecodeError as e:
        raise PlanFormatError(source, f"line {e.lineno} column {e.colno}", f"invalid JSON: {e.msg}") from None
    except ValueError as e:
        raise PlanFormatError(source, "", f"invalid JSON: {e}") from None


def check_writable_folder(folder: Path, option: str) -> None:
    """Refuse (UsageError naming the parameter ``option``) a folder that is not one, or
    where a file cannot be created."""
    import tempfile

    if not folder.is_dir():
        raise UsageError("{%s} {folder}: %s" % (option, "not a folder" if folder.exists()
                                                 else "no such folder"), folder=folder)
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".coopsearch-", suffix=".tmp"):
            pass
    except OSError as e:
        raise UsageError("{%s} {folder}: cannot write there ({why})" % option, folder=folder,
                         why=e.strerror or e) from None
