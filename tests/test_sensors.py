"""The simulated depth camera: ray depths against closed forms, the camera frame, shadows."""

import numpy as np
import pytest

import scopt
from scopt import Box, Cylinder, Sphere
from scopt.errors import ModelError
from scopt.sensors import DepthCamera, cameras_around, ray_depths, shadow_points, simulate_cloud


@pytest.mark.parametrize("shape, expected", [(Box((0.4, 0.4, 0.4)), 0.8), (Sphere(0.25), 0.75),
                                             (Cylinder(0.1, 1.0), 0.9),
                                             (scopt.ConvexMesh.from_points(Box((0.4, 0.4, 0.4)).hull_points()), 0.8)])
def test_central_ray_depth(shape, expected):
    # A camera 1 m out on x looking at the origin: the central ray meets the near face.
    depth = ray_depths(np.array([1.0, 0, 0]), np.array([[-1.0, 0, 0]]), [(shape, np.eye(4))])
    assert depth[0] == pytest.approx(expected, abs=1e-9)


def test_points_lie_on_the_surfaces_and_the_camera_frame_looks_at_the_target():
    camera = DepthCamera.looking_at([1.5, 0.3, 0.8], [0, 0, 0], width=64, height=48)
    z = camera.pose[:3, 2]
    np.testing.assert_allclose(z, -np.array([1.5, 0.3, 0.8]) / np.linalg.norm([1.5, 0.3, 0.8]), atol=1e-12)
    assert camera.pose[2, 1] < 0  # image y points down
    pose = scopt.pose_matrix((0.1, 0.0, 0.0), (0.0, 0.3, 0.0, 0.95))
    points = simulate_cloud([(Cylinder(0.2, 0.3), pose)], [camera])
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    on_side = np.abs(np.hypot(local[:, 0], local[:, 1]) - 0.2) < 1e-9
    on_cap = np.abs(np.abs(local[:, 2]) - 0.15) < 1e-9
    assert len(points) > 150 and np.all(on_side | on_cap) and on_side.any() and on_cap.any()


def test_shadow_points_go_away_from_the_sensor():
    points = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    behind = shadow_points(points, [0, 0, 0], 0.02, step=0.005).reshape(-1, 2, 3)
    assert behind.shape == (5, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(behind, axis=2)[-1], [1.02, 2.02])
    with pytest.raises(ModelError):
        shadow_points(points, [0, 0, 0], -1.0)


def test_cameras_around_face_the_robot_and_take_heights():
    cams = cameras_around([1.0, 0.0, 0.2], 3, distance=1.0, elevation=(1.0, 0.2, 1.0))
    xs = [c.pose[0, 3] for c in cams]
    assert all(x < 1.0 for x in xs)  # on the robot's side of the target
    np.testing.assert_allclose([c.pose[2, 3] for c in cams], [1.2, 0.4, 1.2])
