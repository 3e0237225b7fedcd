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


def test_unseen_cells_next_to_what_a_camera_saw_are_filled_and_observed_free_space_is_not():
    # One camera sees a box from the -x side: the cells behind the seen faces (inside the box)
    # and just past the silhouette are unobserved and next to occupied cells; the space
    # between the camera and the box was seen free; an occluder marked as no obstacle (a
    # robot) carves but fills nothing of its own.
    from scopt.sensors import unseen_points

    r = 0.01
    camera = DepthCamera.looking_at([-1.0, 0.05, 0.3], [0.0, 0.0, 0.0], width=160, height=120)
    box = (Box((0.2, 0.2, 0.2)), np.eye(4))
    points, origins = simulate_cloud([box], [camera], with_origins=True)
    assert np.allclose(origins, camera.pose[:3, 3])
    fill = unseen_points(points, origins, r, 0.01)
    cells = {tuple(c) for c in np.floor(points / r).astype(int)}
    filled = {tuple(c) for c in np.floor(fill / r).astype(int)}
    assert filled and not (filled & cells)
    # each filled cell is within one cell of an occupied one
    occupied = np.array(sorted(cells))
    assert all(np.abs(occupied - np.array(c)).sum(axis=1).min() <= 1 for c in filled)
    # the box's inside, one cell behind the seen face x = -0.1, is filled; the space in front is not
    face = int(np.floor(points[np.abs(points[:, 0] + 0.1) < 1e-9, 0] / r).max())  # the cells of face x = -0.1
    assert (face, 0, 0) in cells and (face + 1, 0, 0) in filled and (face - 1, 0, 0) not in filled
    in_front = fill[:, 0] < -0.1 - r
    assert not np.any(in_front & (np.abs(fill[:, 1]) < 0.08) & (np.abs(fill[:, 2]) < 0.08))
    # deeper filling reaches further into the hidden inside
    assert len(unseen_points(points, origins, r, 0.03)) > 2 * len(fill)
    # points that are no obstacle carve and occupy nothing: no fill at all
    assert len(unseen_points(points, origins, r, 0.03, occupied=np.zeros(len(points), bool))) == 0
    with pytest.raises(ModelError, match="depth"):
        unseen_points(points, origins, r, -0.01)
