"""The distance backend: python-fcl's answers, per thread, and a clear error for another name."""

import threading

import fcl
import numpy as np
import pytest

from scopt.distance_backend import get_backend
from scopt.errors import ModelError
from scopt.geometry import Box, ConvexMesh, Cylinder


def test_distances_are_python_fcl_answers_in_every_thread():
    backend = get_backend()
    rng = np.random.default_rng(3)
    hull = ConvexMesh.from_points(rng.normal(size=(40, 3)) * 0.05)
    obstacles = [(Box((0.3, 0.2, 0.1)), np.eye(4)), (Cylinder(0.05, 0.3), np.eye(4))]
    poses = [rng.normal(size=3) * 0.2 for _ in range(30)]
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)

    def direct(t, shape, pose):
        a = fcl.CollisionObject(hull.to_fcl(), fcl.Transform(np.eye(3), t))
        b = fcl.CollisionObject(shape.to_fcl(), fcl.Transform(pose[:3, :3], pose[:3, 3]))
        result = fcl.DistanceResult()
        d = fcl.distance(a, b, request, result)
        return d, *map(np.array, result.nearest_points)

    expected = [direct(t, s, p) for t in poses for s, p in obstacles]
    assert any(e[0] < 0 for e in expected) and any(e[0] > 0 for e in expected)  # both kinds of answer
    found = {}

    def run(k):
        body = backend.body(hull.to_fcl())
        out = []
        for t in poses:
            backend.set_pose(body, np.eye(3), t)
            for shape, pose in obstacles:
                d, pa, pb = backend.distance(body, backend.obstacle(shape, pose))
                out.append((d, np.array(pa), np.array(pb)))
        found[k] = out

    threads = [threading.Thread(target=run, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for out in found.values():
        for (d, pa, pb), (e, ea, eb) in zip(out, expected):
            assert d == e and np.array_equal(pa, ea) and np.array_equal(pb, eb)


def test_a_swept_hull_is_the_hull_of_its_points():
    backend = get_backend()
    rng = np.random.default_rng(4)
    points = rng.normal(size=(60, 3)) * 0.05 + [0.4, 0.0, 0.0]
    box = backend.obstacle(Box((0.2, 0.2, 0.2)), np.eye(4))
    d, _, _ = backend.distance(backend.hull(points), box)
    assert d == pytest.approx(points[:, 0].min() - 0.1, abs=1e-6)  # the nearest point is the lowest x


def test_an_unknown_backend_names_the_choices():
    with pytest.raises(ModelError, match="unknown distance backend 'coal'; expected one of: fcl"):
        get_backend("coal")
