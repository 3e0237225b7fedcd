"""Reading point-cloud files: .ply (trimesh), .pcd (ASCII and binary; our reader), .npy and
.xyz/.txt (numpy). Every reader returns points (P, 3), m, and raises SceneError naming the
file and what was expected."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .errors import SceneError
from .files import check_input_file

#: file suffix -> what reads it
POINT_FILE_TYPES = {".ply": "PLY (trimesh)", ".pcd": "PCD v0.7, ascii or binary", ".npy": "NumPy (P, 3) array",
                    ".xyz": "text, x y z per line", ".txt": "text, x y z per line"}

_PCD_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("I", 1): "<i1", ("I", 2): "<i2", ("I", 4): "<i4", ("I", 8): "<i8",
              ("U", 1): "<u1", ("U", 2): "<u2", ("U", 4): "<u4", ("U", 8): "<u8"}


def read_point_file(path) -> np.ndarray:
    """Points (P, 3), m, of a point-cloud file chosen by its suffix (`POINT_FILE_TYPES`)."""
    path = check_input_file(path, "point cloud")
    suffix = path.suffix.lower()
    readers = {".ply": read_ply, ".pcd": read_pcd, ".npy": read_npy, ".xyz": read_xyz, ".txt": read_xyz}
    if suffix not in readers:
        raise SceneError(f"unknown point cloud file type {suffix or '(no suffix)'!r}; expected one of "
                         + ", ".join(f"{k} ({v})" for k, v in POINT_FILE_TYPES.items()), path=str(path))
    points = readers[suffix](path)
    if points.ndim != 2 or points.shape[1] != 3:
        raise SceneError(f"expected points (P, 3), got an array of shape {points.shape}", path=str(path))
    return points


def read_npy(path: Path) -> np.ndarray:
    """Points of a .npy file holding a (P, 3) float array (no pickled objects)."""
    try:
        a = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise SceneError(f"not a readable .npy array ({' '.join(str(exc).split())})", path=str(path)) from None
    if not isinstance(a, np.ndarray) or a.dtype.kind not in "fiu":
        raise SceneError(f"expected a numeric (P, 3) array, got dtype {getattr(a, 'dtype', type(a))}", path=str(path))
    return np.asarray(a, dtype=float)


def read_xyz(path: Path) -> np.ndarray:
    """Points of a text file: x y z (m) per line, separated by spaces or commas; '#' comments."""
    rows = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for number, line in enumerate(fh, 1):
            text = line.split("#", 1)[0].replace(",", " ").split()
            if not text:
                continue
            try:
                values = [float(v) for v in text]
            except ValueError:
                raise SceneError(f"line {number}: expected numbers x y z, got {line.strip()[:60]!r}", path=str(path)) from None
            if len(values) < 3:
                raise SceneError(f"line {number}: expected at least three numbers x y z, got {len(values)}",
                                 path=str(path))
            rows.append(values[:3])
    return np.array(rows, dtype=float).reshape(-1, 3)


def read_ply(path: Path) -> np.ndarray:
    """The vertices of a PLY file (a point cloud or a mesh), through trimesh."""
    import trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), file_type="ply", process=False)
    except Exception as exc:  # trimesh raises many kinds; report them as ours
        raise SceneError(f"cannot read PLY ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})",
                         path=str(path)) from None
    vertices = getattr(loaded, "vertices", None)
    if vertices is None:
        raise SceneError("the PLY file has no vertex element", path=str(path))
    return np.asarray(vertices, dtype=float).reshape(-1, 3)


def _pcd_header(raw: bytes, path: Path) -> tuple[dict, int]:
    """The PCD header's fields (key -> list of words) and the byte offset of the data."""
    header, offset = {}, 0
    while True:
        end = raw.find(b"\n", offset)
        if end < 0:
            raise SceneError("PCD header ends before its DATA line", path=str(path))
        line = raw[offset:end].decode("ascii", errors="replace").strip()
        offset = end + 1
        if not line or line.startswith("#"):
            continue
        key, *words = line.split()
        header[key.upper()] = words
        if key.upper() == "DATA":
            return header, offset


def read_pcd(path: Path) -> np.ndarray:
    """The x, y, z fields of a PCD file (DATA ascii or binary; binary_compressed is refused)."""
    raw = path.read_bytes()
    header, offset = _pcd_header(raw, path)
    fields = header.get("FIELDS")
    if not fields or not {"x", "y", "z"} <= set(fields):
        raise SceneError(f"PCD FIELDS must include x y z, got {' '.join(fields or []) or '(none)'}", path=str(path))
    n = len(fields)
    try:
        sizes = [int(s) for s in header.get("SIZE", ["4"] * n)]
        counts = [int(c) for c in header.get("COUNT", ["1"] * n)]
        types = header.get("TYPE", ["F"] * n)
        points = int(header["POINTS"][0]) if "POINTS" in header else (
            int(header["WIDTH"][0]) * int(header.get("HEIGHT", ["1"])[0]))
    except (ValueError, KeyError, IndexError):
        raise SceneError("PCD header: SIZE, COUNT, WIDTH, HEIGHT and POINTS must be integers", path=str(path)) from None
    if not (len(sizes) == len(counts) == len(types) == n):
        raise SceneError(f"PCD header: FIELDS, SIZE, TYPE and COUNT must have one entry per field ({n})", path=str(path))
    kind = header["DATA"][0].lower() if header["DATA"] else ""
    columns = []
    for name, size, t, count in zip(fields, sizes, types, counts):
        if (t.upper(), size) not in _PCD_TYPES:
            raise SceneError(f"PCD field {name!r}: TYPE {t} SIZE {size} is not a PCD number type", path=str(path))
        columns.append((name, _PCD_TYPES[t.upper(), size], count))
    xyz = [sum(c for _, _, c in columns[:fields.index(axis)]) for axis in "xyz"]
    if kind == "ascii":
        text = raw[offset:].decode("ascii", errors="replace").split()
        width = sum(counts)
        if len(text) < points * width:
            raise SceneError(f"PCD ascii data has {len(text)} values; POINTS {points} x {width} values expected",
                             path=str(path))
        try:
            table = np.array(text[:points * width], dtype=float).reshape(points, width)
        except ValueError:
            raise SceneError("PCD ascii data holds a value that is not a number", path=str(path)) from None
        return table[:, xyz]
    if kind == "binary":
        dtype = np.dtype([(f"f{i}", d, (c,)) if c > 1 else (f"f{i}", d) for i, (_, d, c) in enumerate(columns)])
        need = points * dtype.itemsize
        if len(raw) - offset < need:
            raise SceneError(f"PCD binary data has {len(raw) - offset} bytes; POINTS {points} x {dtype.itemsize} "
                             f"= {need} expected", path=str(path))
        table = np.frombuffer(raw, dtype=dtype, count=points, offset=offset)
        return np.stack([table[f"f{fields.index(axis)}"].astype(float).reshape(points, -1)[:, 0] for axis in "xyz"],
                        axis=1)
    if kind == "binary_compressed":
        raise SceneError("PCD DATA binary_compressed is not read; save the cloud as ascii or binary "
                         "(pcl_convert_pcd_ascii_binary <in> <out> 1)", path=str(path))
    raise SceneError(f"PCD DATA must be ascii or binary, got {kind or '(nothing)'!r}", path=str(path))

