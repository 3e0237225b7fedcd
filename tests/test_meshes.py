"""Convex pieces of URDF meshes (scopt.meshes): hull or decomposition under the 1 mm rule, the cache."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import trimesh
from robots_for_tests import write_gantry

import scopt
from scopt.collision import CollisionWorld, Obstacle
from scopt.geometry import ConvexMesh, Sphere
from scopt.meshes import MAX_PIECE_VERTICES, bounded_hull, convex_pieces, point_triangle_distance

# A U in the x-y plane, 0.04 m thick (z): a base 0.12 x 0.03 and two arms 0.03 x 0.06; the notch
# between the arms is 0.06 wide and 0.06 deep.
U_BOXES = np.array([[[-0.06, 0.0, 0.0], [0.06, 0.03, 0.04]],
                    [[0.03, 0.03, 0.0], [0.06, 0.09, 0.04]],
                    [[-0.06, 0.03, 0.0], [-0.03, 0.09, 0.04]]])
NOTCH = np.array([0.0, 0.06, 0.02])


def u_mesh() -> trimesh.Trimesh:
    outline = np.array([[-0.06, 0], [0.06, 0], [0.06, 0.03], [0.06, 0.09], [0.03, 0.09], [0.03, 0.03],
                        [-0.03, 0.03], [-0.03, 0.09], [-0.06, 0.09], [-0.06, 0.03]])
    faces = np.array([[0, 1, 2], [0, 2, 5], [0, 5, 6], [0, 6, 9], [5, 2, 3], [5, 3, 4], [9, 6, 7], [9, 7, 8]])
    return trimesh.creation.extrude_triangulation(outline, faces, 0.04)


def outside_u(points) -> np.ndarray:
    """Distance (m) of points (P, 3) outside the U (0 inside), exactly: the nearest of its boxes."""
    lo, hi = U_BOXES[:, 0][None], U_BOXES[:, 1][None]
    gap = np.maximum(np.maximum(lo - points[:, None], points[:, None] - hi), 0.0)
    return np.linalg.norm(gap, axis=2).min(axis=1)


@pytest.fixture(scope="module")
def u_robot(tmp_path_factory):
    """A gantry carrying the U (decomposition on, a fresh cache), and the time of its first load (s)."""
    folder = tmp_path_factory.mktemp("u")
    mesh = u_mesh()
    assert mesh.is_watertight and abs(mesh.volume - 0.12 * 0.03 * 0.04 - 2 * 0.03 * 0.06 * 0.04) < 1e-9
    mesh.export(folder / "u.stl")
    urdf = write_gantry(folder, '<mesh filename="u.stl"/>')
    saved = {k: os.environ.get(k) for k in ("SCOPT_CACHE_DIR", "SCOPT_MESH_DECOMPOSITION")}
    os.environ["SCOPT_CACHE_DIR"] = str(folder / "cache")
    os.environ["SCOPT_MESH_DECOMPOSITION"] = "on"
    t0 = time.perf_counter()
    robot = scopt.load_robot(urdf)
    first = time.perf_counter() - t0
    yield robot, urdf, first
    for key, value in saved.items():
        os.environ.pop(key) if value is None else os.environ.__setitem__(key, value)


def test_a_u_shaped_mesh_is_decomposed_within_1mm_of_the_real_mesh(u_robot):
    robot, _, _ = u_robot
    (conversion,) = robot.mesh_conversions["body"]
    assert conversion.method == "decomposition" and len(conversion.pieces) >= 2
    assert conversion.hull_protrusion > 0.02  # the hull bridges the 60 mm notch
    assert len(robot.collision_bodies) == len(conversion.pieces)
    worst = 0.0
    for k, body in enumerate(robot.collision_bodies):
        hull = trimesh.convex.convex_hull(body.shape.vertices)
        samples = np.vstack([trimesh.sample.sample_surface(hull, 4000, seed=k)[0], hull.vertices])
        worst = max(worst, outside_u(samples).max())
    assert worst <= 1.0e-3 + 1e-9, worst * 1e3
    assert conversion.protrusion <= 1.0e-3
    assert 0.0 <= conversion.coverage_gap < 0.01  # measured and reported (m)


def test_the_notch_is_free_with_the_pieces_but_not_with_the_hull(u_robot):
    robot, _, _ = u_robot
    probe = Obstacle.at("probe", Sphere(0.004), NOTCH)
    clearance = CollisionWorld(robot, [probe]).distances(np.zeros(3)).distance.min()
    assert clearance > 0.02  # 30 mm from the arms and the base, less the probe's 4 mm
    import fcl

    hull = ConvexMesh.from_points(u_mesh().vertices)  # what the link was before: its hull swallows the probe
    d = fcl.distance(fcl.CollisionObject(hull.to_fcl(), fcl.Transform()),
                     fcl.CollisionObject(fcl.Sphere(0.004), fcl.Transform(NOTCH)),
                     fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())
    assert d < 0


def test_the_second_load_reads_the_cache_without_coacd(u_robot, monkeypatch):
    import coacd

    robot, urdf, first = u_robot

    def no_coacd(*args, **kwargs):
        raise AssertionError("coacd called on a cached mesh")

    monkeypatch.setattr(coacd, "run_coacd", no_coacd)
    t0 = time.perf_counter()
    again = scopt.load_robot(urdf)
    second = time.perf_counter() - t0
    (conversion,) = again.mesh_conversions["body"]
    assert conversion.cached and second < first / 3, (first, second)
    for a, b in zip(robot.collision_bodies, again.collision_bodies):
        assert np.array_equal(a.shape.vertices, b.shape.vertices)


def test_inspect_lines_report_the_decomposition_and_its_coverage(u_robot):
    from scopt.cli.inspect import collision_model_lines

    robot, _, _ = u_robot
    lines = collision_model_lines(robot, CollisionWorld(robot, []))
    (line,) = [line for line in lines if line.startswith("mesh of body")]
    assert "convex pieces" in line and "uncovered: max" in line and "outside the mesh" in line


def test_convex_meshes_keep_their_hull_and_shipped_robots_skip_the_conversion(tmp_path):
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    box.export(tmp_path / "box.stl")
    conversion = convex_pieces(tmp_path / "box.stl")
    assert conversion.method == "hull" and conversion.hull_protrusion < 1e-9 and conversion.coverage_gap < 1e-9
    assert scopt.load_robot("panda").mesh_conversions == {}  # prepared pieces, read as they are


def test_large_hulls_are_simplified_inside_the_hull():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(5000, 3))
    points = 0.1 * points / np.linalg.norm(points, axis=1, keepdims=True)  # a 10 cm sphere: 5000 hull vertices
    kept = bounded_hull(points)
    assert len(kept) <= MAX_PIECE_VERTICES
    full = trimesh.convex.convex_hull(points)
    # every kept vertex is one of the points (so the simplified hull lies inside), and little is lost
    assert np.isin(kept.view([("", kept.dtype)] * 3), points.view([("", points.dtype)] * 3)).all()
    small = trimesh.convex.convex_hull(kept)
    gap = point_triangle_distance(full.vertices, small.triangles)
    assert gap.max() < 0.004 and small.volume > 0.95 * full.volume


def test_a_decomposition_that_leaves_too_much_uncovered_gives_way_to_the_hull(tmp_path, monkeypatch, caplog):
    """The U's pieces leave a few mm of its surface uncovered; with the limit below that, the
    hull (which covers everything, so errs only towards false collisions) is used and said so."""
    from scopt import meshes

    u_mesh().export(tmp_path / "u.stl")
    monkeypatch.setenv("SCOPT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("SCOPT_MESH_DECOMPOSITION", "on")
    monkeypatch.setattr(meshes, "MAX_UNCOVERED", 1e-6)
    with caplog.at_level("WARNING", logger="scopt.meshes"):
        conversion = convex_pieces(tmp_path / "u.stl")
    assert conversion.method == "hull" and len(conversion.pieces) == 1
    assert conversion.coverage_gap < 1e-6 and conversion.protrusion > 0.02  # the hull bridges the notch
    assert "uncovered" in caplog.text and "u.stl" in caplog.text


def test_the_coarse_to_fine_protrusion_is_exact_or_an_upper_bound_on_a_closed_mesh():
    """Points settled from a measured neighbour (inside its surface-free ball, or by the 1-Lipschitz
    bound) never get less than their true protrusion (the distance outside the U, exact), and with
    no bound allowed they get exactly it wherever the sign is measured."""
    from scopt.meshes import SIGN_WITHIN, Original

    orig = Original(u_mesh())
    assert orig.closed
    rng = np.random.default_rng(4)
    grid = rng.uniform([-0.07, -0.01, -0.01], [0.07, 0.1, 0.05], size=(6000, 3))
    shell = trimesh.sample.sample_surface(u_mesh().convex_hull, 6000, seed=5)[0]
    points = np.vstack([grid, shell, shell + rng.normal(scale=0.002, size=shell.shape)])
    true = outside_u(points)
    exact = orig.protrusion(points)
    far = true > SIGN_WITHIN + 1e-9
    assert np.all(exact >= true - 1e-9) and np.allclose(exact[far], true[far], atol=1e-9)
    assert np.all(exact[~far] <= SIGN_WITHIN + 1e-9)  # near the surface: the distance, an upper bound
    bounded = orig.protrusion(points, bound_below=0.8e-3)
    assert np.all(bounded >= true - 1e-9)
    assert np.all(bounded <= np.maximum(exact, 0.8e-3) + 1e-9)


def test_giving_up_early_reports_a_lower_bound_of_the_final_under_coverage():
    """decompose stops as soon as a mesh vertex is provably further than give_up_beyond from
    every piece; the gap it reports is never more than the finished decomposition's. (The U
    subdivided, so that it has vertices where trimming uncovers its surface.)"""
    from scopt.meshes import Original, Uncovered, _coverage, decompose

    mesh = u_mesh().subdivide_to_size(0.004)
    orig = Original(mesh)
    pieces = decompose(mesh, orig)
    gap = _coverage(mesh, pieces)[0]
    assert gap > 1e-4  # trimming to 1 mm leaves some of the U uncovered
    with pytest.raises(Uncovered) as raised:
        decompose(mesh, orig, give_up_beyond=1e-5)
    assert 1e-5 < raised.value.gap <= gap + 1e-9
    assert len(decompose(mesh, orig, give_up_beyond=gap)) == len(pieces)
