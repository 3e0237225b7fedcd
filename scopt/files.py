"""Reading input files and writing output files: the size limit of every file scopt reads,
and one atomic writer for every file scopt writes.

    read_input_text("scene.yaml", "scene")          # SceneError: missing, a folder, too big, not UTF-8

    check_output_path("traj.json")                  # before the work: fails early, writes nothing
    write_text("traj.json", text, overwrite=False)  # after it

A file is written to a temporary file in the same folder, then renamed into place, so an
interrupted run never leaves half a file. No file is replaced unless asked (`overwrite`); an
input of the same command (`inputs`) and anything that is not a regular file (a folder, a
device such as /dev/null, a pipe) are never written over, even when overwriting is asked.
Every refusal is an `OutputError` naming the path and the reason, in one line.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import OutputError, SceneError

__all__ = ["MAX_INPUT_BYTES", "check_input_file", "check_output_path", "parse_error_text", "read_input_text",
           "write_atomic", "write_figure", "write_text"]

#: largest scene, request, trajectory or mesh file scopt reads, bytes (100 MB)
MAX_INPUT_BYTES = 100_000_000


def check_input_file(path, what: str) -> Path:
    """The Path of an existing regular file of at most MAX_INPUT_BYTES; SceneError naming the file
    otherwise ("<what> file not found", "is a folder", ...)."""
    p = Path(path)
    if not p.exists():
        raise SceneError(f"{what} file not found", path=str(p))
    if p.is_dir():
        raise SceneError(f"is a folder, expected a {what} file", path=str(p))
    if not p.is_file():
        raise SceneError(f"is not a regular file (a device, pipe or socket), expected a {what} file", path=str(p))
    size = p.stat().st_size
    if size > MAX_INPUT_BYTES:
        raise SceneError(f"the {what} file has {size} bytes; at most {MAX_INPUT_BYTES} (100 MB) are read", path=str(p))
    return p


def parse_error_text(exc: Exception) -> str:
    """A parser's ValueError (or RecursionError) in a reader's words, one line: Python's int()
    refuses integers of more than 4300 digits and says so in terms of Python."""
    text = " ".join(str(exc).split())
    if isinstance(exc, RecursionError):
        return "nested too deeply"
    return "an integer with more than 4300 digits" if "integer string conversion" in text else text


def read_input_text(path, what: str) -> str:
    """The text (UTF-8) of an input file checked by `check_input_file`; SceneError naming the file."""
    p = check_input_file(path, what)
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read the {what} file ({type(exc).__name__}: {exc})", path=str(p)) from None


def _same_file(a: Path, b) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output_path(path, *, overwrite: bool = False, inputs=()) -> Path:
    """The Path `path` as a place to write a new file; OutputError when it cannot be one.

    overwrite: an existing regular file may be replaced; inputs: paths (None entries are
    skipped) that must never be written over, e.g. the scene the output is computed from.
    """
    p = Path(path)
    if p.exists():
        if any(x is not None and _same_file(p, x) for x in inputs):
            raise OutputError(p, "is an input file of this command; give another file name", "input")
        if p.is_dir():
            raise OutputError(p, "is a folder; give a file name", "not_regular")
        if not p.is_file():
            raise OutputError(p, "is not a regular file (a device, pipe or socket); give a file name", "not_regular")
        if not overwrite:
            raise OutputError(p, "file exists", "exists")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(p, f"folder {folder} does not exist", "no_folder")
    return p


def write_atomic(path, write, *, overwrite: bool = False, inputs=()) -> Path:
    """Write a file through `write(temporary_path)`, then rename it to `path`.

    The temporary file lives in the target's folder (the rename is atomic) and gets the
    permissions of a normally created file. Without `overwrite` the rename never replaces a
    file, even one that appeared while writing. Returns the Path written.
    """
    p = check_output_path(path, overwrite=overwrite, inputs=inputs)
    folder = str(p.parent) if str(p.parent) else "."
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=folder)
    except OSError as exc:
        raise OutputError(p, f"cannot write here ({exc.strerror or exc})", "write") from None
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes the file private
        _publish(tmp, p, overwrite)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return p


def _publish(tmp: str, p: Path, overwrite: bool) -> None:
    if overwrite:
        check_output_path(p, overwrite=True)  # still a regular file (or nothing) just before the rename
        os.replace(tmp, p)
        return
    try:
        os.link(tmp, p)  # fails, rather than replaces, when the file exists
    except FileExistsError:
        raise OutputError(p, "file exists", "exists") from None
    except OSError:  # a file system without hard links: check, then rename
        check_output_path(p)
        os.replace(tmp, p)


def write_text(path, text: str, *, overwrite: bool = False, inputs=()) -> Path:
    """Write `text` (UTF-8) to `path` atomically; see `write_atomic`."""

    def write(tmp):
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)

    return write_atomic(path, write, overwrite=overwrite, inputs=inputs)


def write_figure(fig, path, *, overwrite: bool = False, inputs=(), dpi: int = 100) -> Path:
    """Save a matplotlib figure atomically, in the format the file name asks for (.png, .pdf,
    .svg, ...; PNG for any other name); see `write_atomic`."""
    p = Path(path)
    suffix = p.suffix.lower().lstrip(".")
    fmt = suffix if suffix in fig.canvas.get_supported_filetypes() else "png"
    return write_atomic(p, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi), overwrite=overwrite, inputs=inputs)
