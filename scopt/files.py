"""Writing output files: one atomic writer for every file scopt writes.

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

from .errors import OutputError

__all__ = ["check_output_path", "write_atomic", "write_figure", "write_text"]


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
