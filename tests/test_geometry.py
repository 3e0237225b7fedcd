"""Shapes own their behaviour: bounds, hulls, drawing, closed-form distances, scene parsing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import fcl
import numpy as np
import pytest

import scopt
from scopt.errors import ModelError
from scopt.geometry import SHAPE_TYPES, Box, Capsule, ConvexMesh, Cylinder, Shape, Sphere, hull_triangles, hull_vertex_subset
from scopt.scenes import load_scene, obstacle_types

MESH = ConvexMesh.from_points(np.random.default_rng(1).normal(size=(30, 3)) * [0.1, 0.2, 0.05])
SHAPES = [Box((0.3, 0.2, 0.5)), Sphere(0.15), Cylinder(0.1, 0.4), Capsule(0.08, 0.3), MESH]


def surface_samples(shape, count=400, seed=0):
    """Points on the shape's surface: random directions pushed out until FCL says they touch."""
    rng = np.random.default_rng(seed)
    obj = fcl.CollisionObject(shape.to_fcl(), fcl.Transform())
    probe = fcl.CollisionObject(fcl.Sphere(1e-4), fcl.Transform())
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    points = []
    for d in rng.normal(size=(count, 3)):
        probe.setTranslation(2.0 * d / np.linalg.norm(d))
        result = fcl.DistanceResult()
        fcl.distance(obj, probe, request, result)
        points.append(np.array(result.nearest_points[0]))
    return np.array(points)


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_bounds_spheres_and_hulls_contain_the_shape(shape):
    pts = surface_samples(shape)
    lo, hi = shape.local_bounds()
    assert np.all(pts >= lo - 1e-6) and np.all(pts <= hi + 1e-6)
    centre, radius = shape.bounding_sphere()
    assert np.linalg.norm(pts - centre, axis=1).max() <= radius + 1e-6
    # the hull of hull_points contains the shape, and sticks out of it by at most hull_excess
    hull = ConvexMesh.from_points(shape.hull_points())
    hull_obj = fcl.CollisionObject(hull.to_fcl(), fcl.Transform())
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    inside = [fcl.distance(hull_obj, fcl.CollisionObject(fcl.Sphere(1e-6), fcl.Transform(np.eye(3), 0.999 * p)),
                           request, fcl.DistanceResult()) for p in pts[:40]]
    assert max(inside) <= 1e-4
    if shape.sphere_distance(np.zeros(3), 0.0) is not None:  # exact point distances (meshes: their own hull)
        excess = 0.26 * shape.radius if isinstance(shape, Sphere) else shape.hull_excess()  # spheres sweep exactly
        sticking_out = max(shape.sphere_distance(p, 0.0).distance for p in hull.vertices)
        assert sticking_out <= excess + 1e-9
        assert sticking_out >= 0.5 * excess  # and the bound is not loose


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_sphere_distance_is_closed_form_or_none(shape):
    rng = np.random.default_rng(3)
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    obj = fcl.CollisionObject(shape.to_fcl(), fcl.Transform())
    for c in rng.uniform(-0.4, 0.4, size=(30, 3)):
        exact = shape.sphere_distance(c, 0.05)
        if isinstance(shape, ConvexMesh):
            assert exact is None  # no closed form: FCL does it
            return
        ball = fcl.CollisionObject(fcl.Sphere(0.05), fcl.Transform(np.eye(3), c))
        assert exact.distance == pytest.approx(fcl.distance(obj, ball, request, fcl.DistanceResult()), abs=3e-4)
        assert np.linalg.norm(exact.normal) == pytest.approx(1.0)
        # the surface point plus the (gap + radius) along the normal is the centre
        gap = exact.distance + 0.05
        np.testing.assert_allclose(exact.surface + gap * exact.normal, c, atol=1e-9)


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_describe_and_drawing(shape):
    assert "\n" not in shape.describe() and shape.describe()
    polygons = shape.surface_polygons()
    assert polygons and all(p.ndim == 2 and p.shape[1] == 3 for p in polygons)
    lo, hi = shape.local_bounds()
    pts = np.vstack(polygons)
    assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9)
    assert SHAPE_TYPES[shape.scene_type] is type(shape)


def test_shape_constructors_raise_model_errors_naming_the_dimension():
    for make, words in [(lambda: Box((1, 0, 1)), "box size"), (lambda: Sphere(-1), "sphere radius"),
                        (lambda: Cylinder(0.1, 0), "cylinder length"), (lambda: Capsule(0.0, 1), "capsule radius"),
                        (lambda: ConvexMesh.from_points(np.zeros((3, 3))), "four finite points"),
                        (lambda: ConvexMesh.from_points(np.zeros((5, 3))), "span a volume")]:
        with pytest.raises(ModelError, match=words):
            make()
    with pytest.raises(ValueError):  # ModelError is still a ValueError
        Sphere(float("nan"))


@dataclass(frozen=True)
class Slab(Shape):
    """A new obstacle type defined outside the package: a square plate of side `side`, thickness 2 cm."""

    side: float
    scene_type: ClassVar[str] = "test_slab"
    scene_keys: ClassVar[tuple] = (("side",), ())

    def _box(self):
        return Box((self.side, self.side, 0.02))

    @classmethod
    def from_fields(cls, f, value, field):
        return cls(f.number(value["side"], f"{field}.side", positive=True))

    @classmethod
    def from_urdf(cls, attributes, resolve_path):
        return cls(float(attributes["side"]))

    def to_fcl(self):
        return self._box().to_fcl()

    def local_bounds(self):
        return self._box().local_bounds()

    def hull_points(self):
        return self._box().hull_points()

    def describe(self):
        return f"side {self.side:g}"

    def surface_polygons(self, sides=24):
        return self._box().surface_polygons(sides)


def test_a_new_obstacle_type_is_one_class(tmp_path):
    try:
        assert obstacle_types()["test_slab"] == (("side",), ())  # defining the class registered it
        path = tmp_path / "slab.yaml"
        path.write_text("robot: point2d\nstart: [-0.5, 0]\ngoal: [1, 0]\n"
                        "obstacles:\n  - {name: plate, type: test_slab, side: 0.4, position: [0.25, 0, 0]}\n")
        problem = load_scene(path)
        assert isinstance(problem.world.obstacles[0].shape, Slab)
        d = problem.world.distances([0.25, 0.0]).distance
        assert len(d) == 1 and d[0] < 0  # the point robot sits inside the plate
        report = scopt.validate(problem, np.linspace(problem.start, problem.goal, 5))
        assert not report.collision_free
    finally:
        SHAPE_TYPES.pop("test_slab", None)


def test_collada_meshes_read_with_the_plain_install(tmp_path):
    """.dae meshes (Kinova, Baxter, many ROS descriptions) load: pycollada is a core dependency."""
    import trimesh

    from scopt.geometry import load_convex_mesh

    path = tmp_path / "box.dae"
    path.write_bytes(trimesh.exchange.dae.export_collada(trimesh.creation.box((0.1, 0.2, 0.3))))
    mesh = load_convex_mesh(path)
    np.testing.assert_allclose(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0), [0.1, 0.2, 0.3], atol=1e-6)


# --------------------------------------------------------------- coarse hull vertex subsets


def _distance_to_hull(points: np.ndarray, target: np.ndarray) -> float:
    """Distance from target (3,) to the convex hull of points (K, 3): min |sum l_i p_i - target|
    over l >= 0 with sum l = 1, by non-negative least squares with the sum as a heavy row
    (independent of the FCL check the code uses)."""
    from scipy.optimize import nnls

    A = np.vstack([(points - target).T, 1e3 * np.ones((1, len(points)))])
    lam = nnls(A, np.r_[0.0, 0.0, 0.0, 1e3])[0]
    return float(np.linalg.norm((points - target).T @ (lam / lam.sum())))


@pytest.mark.parametrize("tolerance", [0.5e-3, 1e-3, 2e-3])
def test_hull_vertex_subset_covers_every_vertex_within_the_tolerance(tolerance):
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(1500, 3))
    points = 0.05 * directions / np.linalg.norm(directions, axis=1, keepdims=True) * [1.0, 0.7, 1.6]  # an ellipsoid
    kept = hull_vertex_subset(points, tolerance)
    assert 4 <= len(kept) < 0.6 * len(hull_triangles(points)[0])  # a smooth surface needs fewer at a mm
    assert np.all(np.diff(kept) > 0)  # sorted, unique: the model keeps the points' order
    worst = max(_distance_to_hull(points[kept], p) for p in points[::5])
    assert worst <= tolerance + 1e-6
    # The subset lies inside the hull: no point of it is a new one.
    assert set(kept.tolist()) <= set(hull_triangles(points)[0].tolist())


def test_hull_vertex_subset_without_tolerance_keeps_every_hull_vertex():
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.1, 0.1, size=(60, 3))
    np.testing.assert_array_equal(hull_vertex_subset(points, 0.0), hull_triangles(points)[0])


def test_hull_vertex_subset_of_flat_points_keeps_them_all():
    points = np.c_[np.random.default_rng(5).uniform(size=(20, 2)), np.zeros(20)]
    np.testing.assert_array_equal(hull_vertex_subset(points, 1e-3), np.arange(20))


def _answers(convex, probes):
    """FCL's distance and nearest point on `convex` for each probe object."""
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    out = []
    for probe in probes:
        result = fcl.DistanceResult()
        d = fcl.distance(fcl.CollisionObject(convex, fcl.Transform()), probe, request, result)
        out.append((d, *result.nearest_points[0]))
    return np.array(out)


def test_staged_convex_is_the_plain_convex_in_every_thread():
    # fcl_convex_points hands python-fcl its points through a reused per-thread staging
    # buffer (2-3x cheaper than python-fcl's own per-vertex conversion): the geometry FCL
    # gets must be exactly the plain build's, growing the buffer, from several threads at
    # once, and after the buffer is overwritten by the next build.
    import threading

    from scopt import geometry
    from scopt.geometry import fcl_convex_points

    assert geometry._staging_works(), "the staged build should work with this python-fcl"
    rng = np.random.default_rng(0)
    probes = [fcl.CollisionObject(fcl.Box(*rng.uniform(0.05, 0.3, 3)), fcl.Transform(rng.normal(size=3) * 0.4))
              for _ in range(6)]
    clouds = [rng.normal(size=(n, 3)) * 0.2 for n in (4, 30, 300, 900, 50)]
    expected = [_answers(fcl.Convex(np.ascontiguousarray(c), 0, []), probes) for c in clouds]
    failures = []

    def work(seed):
        order = np.random.default_rng(seed).permutation(len(clouds))
        built = [(i, fcl_convex_points(clouds[i])) for i in order for _ in range(3)]
        for i, convex in built:  # every build checked after all of this thread's later ones
            if not np.array_equal(_answers(convex, probes), expected[i]):
                failures.append((seed, i))

    threads = [threading.Thread(target=work, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures
    # Strided and integer input is accepted like the plain build's.
    assert np.array_equal(_answers(fcl_convex_points(clouds[2][::2]), probes),
                          _answers(fcl.Convex(np.ascontiguousarray(clouds[2][::2]), 0, []), probes))
    corners = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    assert np.array_equal(_answers(fcl_convex_points(np.array(corners)), probes),
                          _answers(fcl.Convex(np.array(corners, dtype=float), 0, []), probes))


def test_shipped_meshes_read_without_trimesh_give_trimesh_hulls():
    """A shipped robot's prepared OBJ files are read directly (no trimesh import, most of a
    `scopt plan`'s start-up): the same hull vertices, in the same order, as through trimesh."""
    from pathlib import Path

    from scopt.geometry import load_convex_mesh, load_shipped_convex_mesh

    files = sorted(Path(scopt.__file__).parent.glob("robots/*/meshes/*.obj"))
    assert len(files) >= 15
    for f in files:
        for scale in ((1.0, 1.0, 1.0), (1.0, 2.0, 0.5)):
            fast, slow = load_shipped_convex_mesh(f, scale), load_convex_mesh(f, scale)
            assert np.array_equal(fast.vertices, slow.vertices), f.name


def test_loading_the_shipped_panda_does_not_import_trimesh():
    import subprocess
    import sys

    code = "import sys, scopt; scopt.load_robot('panda'); print('trimesh' in sys.modules, 'scipy.optimize' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_a_shipped_mesh_that_does_not_parse_goes_through_trimesh(tmp_path):
    """Not in scopt's own format (no vertex lines): the general reader answers, with its errors."""
    from scopt.errors import SceneError
    from scopt.geometry import load_shipped_convex_mesh

    bad = tmp_path / "bad.obj"
    bad.write_text("o nothing here\n")
    with pytest.raises(SceneError, match="bad.obj"):
        load_shipped_convex_mesh(bad)
