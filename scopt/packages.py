"""`package://` and `file://` URIs of robot descriptions -> files, through a package search path.

The search path is, in order: the folders given by the caller (`load_robot(...,
package_path=[...])`, `--package-path`), the folders of the `ROS_PACKAGE_PATH` environment
variable, then the URDF's own folder and every folder above it (a description unpacked as
`<pkg>/urdf/robot.urdf` finds its own meshes with no path at all). In each folder of the
search path a package is found as ROS 1 and ROS 2 find it: the folder itself, or a folder
below it (at most `MAX_CRAWL_DEPTH` levels down, nearest first), whose `package.xml` has
`<name>pkg</name>` or whose folder name is `pkg`.

URIs: `package://pkg/rest`, `package:///pkg/rest` (three slashes, as some descriptions
write it), `file:///abs/path`, `file://relative` and plain paths (relative to the URDF).
An unresolved URI raises `RobotModelError` naming the URI, the URDF field and every place tried.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

from .errors import RobotModelError

__all__ = ["MAX_CRAWL_DEPTH", "PackageResolver", "package_search_path", "split_package_uri"]

#: how many folder levels below a search-path folder are crawled for packages
MAX_CRAWL_DEPTH = 4
#: folders never crawled into (build trees and version control)
_SKIP = {".git", ".hg", ".svn", "__pycache__", "node_modules", "build", "devel", "log"}


def package_search_path(package_path=None) -> list:
    """The caller's folders, then `ROS_PACKAGE_PATH`'s: a list of Paths (URDF folders excluded).

    package_path: None, one folder, an `os.pathsep`-separated string or a list of folders."""
    folders = []
    if package_path is not None:
        items = [package_path] if isinstance(package_path, (str, os.PathLike)) else list(package_path)
        for item in items:
            folders += [Path(p) for p in str(item).split(os.pathsep) if p]
    folders += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return list(dict.fromkeys(folders))


def split_package_uri(uri: str) -> tuple:
    """(package name, path inside the package) of `package://pkg/rest` or `package:///pkg/rest`."""
    rest = uri[len("package://"):].lstrip("/")
    package, _, inner = rest.partition("/")
    return package, inner


@lru_cache(maxsize=256)
def _package_xml_name(folder: str) -> str | None:
    """The <name> of `folder`/package.xml, None without a readable one."""
    try:
        name = ET.parse(Path(folder) / "package.xml").getroot().findtext("name")
    except (ET.ParseError, OSError):
        return None
    return name.strip() if name else None


def _is_package(folder: Path, package: str) -> bool:
    """`folder` is the package: its package.xml names it (ROS 1), or the folder has its name
    (ROS 2 install trees: <prefix>/share/<package>; example-robot-data's package.xml names
    another package than its URIs do)."""
    if folder.name == package:
        return True
    return (folder / "package.xml").is_file() and _package_xml_name(str(folder)) == package


def _find_package(root: Path, package: str, depth: int = MAX_CRAWL_DEPTH) -> list:
    """Folders at or below `root` that are the package `package`, nearest first (a crawl stops
    descending at any package.xml, as rospack does)."""
    found, level = [], [root]
    for _ in range(depth + 1):
        below = []
        for folder in level:
            if _is_package(folder, package):
                found.append(folder)
                continue
            if (folder / "package.xml").is_file() and folder is not root:
                continue  # another package: ROS does not look inside it
            try:
                below += sorted(p for p in folder.iterdir() if p.is_dir() and p.name not in _SKIP
                                and not p.name.startswith("."))
            except OSError:
                pass
        if found:
            return found
        level = below
    return found


class PackageResolver:
    """Resolves the file references of one URDF: `resolver(uri, field)` -> Path of an existing file.

    urdf_dir: the URDF's folder; package_path: the caller's folders (see `package_search_path`)."""

    def __init__(self, urdf_dir: str | Path, package_path=None, source: str = ""):
        self.urdf_dir = Path(urdf_dir).absolute()
        self.real_dir = self.urdf_dir.resolve()  # a symlinked description also looks above its target
        self.search_path = package_search_path(package_path)
        self.source = source
        self._packages: dict = {}

    def candidates(self, uri: str) -> list:
        """Every file the URI may name, in the order they are tried."""
        if uri.startswith("file://"):
            p = Path(uri[len("file://"):])
            return [p if p.is_absolute() else self.urdf_dir / p]
        if not uri.startswith("package://"):
            p = Path(uri)
            return [p if p.is_absolute() else self.urdf_dir / p]
        package, inner = split_package_uri(uri)
        out = []
        for root in self.search_path:
            out += [folder / inner for folder in self._package_folders(root, package)]
        for folder in dict.fromkeys((self.urdf_dir, self.real_dir)):
            for parent in [folder, *folder.parents]:
                if parent.name == package:
                    out.append(parent / inner)
                out.append(parent / package / inner)
        out.append(self.urdf_dir / inner)  # a description copied flat next to its meshes
        return list(dict.fromkeys(out))

    def _package_folders(self, root: Path, package: str) -> list:
        key = (root, package)
        if key not in self._packages:
            self._packages[key] = _find_package(root, package) if root.is_dir() else []
        return self._packages[key]

    def __call__(self, uri: str, field: str | None = None) -> Path:
        tried = self.candidates(uri)
        for path in tried:
            if path.is_file():
                return path
        hint = ""
        if uri.startswith("package://"):
            package = split_package_uri(uri)[0]
            missing = [str(r) for r in self.search_path if not self._package_folders(r, package)]
            if missing:
                hint += f"; no package {package!r} below {', '.join(missing)}"
            hint += ("; give the folder that holds the package with package_path= (load_robot), "
                     "--package-path (CLI) or ROS_PACKAGE_PATH")
        shown = ", ".join(str(p) for p in tried[:12]) + (f" and {len(tried) - 12} more" if len(tried) > 12 else "")
        raise RobotModelError(f"mesh file not found: {uri!r}; tried {shown}{hint}", path=self.source or None,
                              field=field)
