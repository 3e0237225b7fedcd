"""Point-cloud files: round trips of every format and one-line errors for bad input."""

import numpy as np
import pytest

from scopt.errors import SceneError
from scopt.point_files import read_point_file

POINTS = np.array([[0.1, -0.2, 0.3], [1.5, 0.25, -0.75], [0.0, 0.0, 1.0]])


def pcd_bytes(points, kind="binary", extra_field=True):
    """A PCD v0.7 file of points, with an rgb field after x y z when `extra_field`."""
    fields = "x y z rgb" if extra_field else "x y z"
    n = 4 if extra_field else 3
    head = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS {fields}\nSIZE {' '.join(['4'] * n)}\nTYPE {' '.join(['F'] * n)}\n"
            f"COUNT {' '.join(['1'] * n)}\nWIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
            f"POINTS {len(points)}\nDATA {kind}\n").encode()
    table = np.column_stack([points, np.full(len(points), 7.0)]) if extra_field else points
    if kind == "ascii":
        return head + "".join(" ".join(f"{v:.7g}" for v in row) + "\n" for row in table).encode()
    return head + table.astype("<f4").tobytes()


@pytest.mark.parametrize("kind", ["npy", "xyz", "ply", "pcd-ascii", "pcd-binary"])
def test_round_trip(tmp_path, kind):
    if kind == "npy":
        path = tmp_path / "c.npy"
        np.save(path, POINTS)
    elif kind == "xyz":
        path = tmp_path / "c.xyz"
        path.write_text("# x y z\n" + "".join(f"{x}, {y}, {z}\n" for x, y, z in POINTS))
    elif kind == "ply":
        import trimesh

        path = tmp_path / "c.ply"
        path.write_bytes(trimesh.PointCloud(POINTS).export(file_type="ply"))
    else:
        path = tmp_path / "c.pcd"
        path.write_bytes(pcd_bytes(POINTS, kind.split("-")[1]))
    np.testing.assert_allclose(read_point_file(path), POINTS, atol=1e-6)


BAD = {
    "suffix": ("c.las", b"", "unknown point cloud file type '.las'"),
    "compressed": ("c.pcd", pcd_bytes(POINTS, "binary_compressed"), "binary_compressed is not read"),
    "no xyz": ("c.pcd", b"VERSION 0.7\nFIELDS a b c\nPOINTS 1\nDATA ascii\n1 2 3\n", "FIELDS must include x y z"),
    "truncated": ("c.pcd", pcd_bytes(POINTS)[:-5], "bytes; POINTS 3"),
    "short ascii": ("c.pcd", pcd_bytes(POINTS, "ascii")[:-20], "POINTS 3 x 4 values"),
    "no data line": ("c.pcd", b"VERSION 0.7\nFIELDS x y z\n", "before its DATA line"),
    "xyz word": ("c.xyz", b"0 0 0\n1 two 3\n", "line 2: expected numbers"),
    "xyz short": ("c.xyz", b"0 0\n", "line 1: expected at least three"),
    "npy shape": ("c.npy", None, r"expected points \(P, 3\), got an array of shape \(4, 2\)"),
    "ply garbage": ("c.ply", b"not a ply file at all", "cannot read PLY"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_give_one_line_errors_naming_the_file(tmp_path, case):
    name, data, words = BAD[case]
    path = tmp_path / name
    if data is None:
        np.save(path, np.zeros((4, 2)))
    else:
        path.write_bytes(data)
    with pytest.raises(SceneError, match=words) as info:
        read_point_file(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="point cloud file not found"):
        read_point_file(tmp_path / "nothing.pcd")
