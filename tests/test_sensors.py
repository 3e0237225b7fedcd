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


def test_realsense_d435_preset_spans_the_datasheet_field_of_view():
    from scopt.sensors import REALSENSE_D435

    cam = DepthCamera.looking_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], **REALSENSE_D435)
    rays = cam.ray_directions().reshape(cam.height, cam.width, 3)

    def angle(u, v):
        return np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0)))

    pixel = 87.0 / 848  # the outer rays go through pixel centres, half a pixel in from each edge
    mid_row, mid_col = rays[cam.height // 2], rays[:, cam.width // 2]
    assert abs(angle(mid_row[0], mid_row[-1]) - (87.0 - pixel)) < 0.05
    assert 55.0 <= angle(mid_col[0], mid_col[-1]) <= 61.0  # the datasheet's 58 +- 3 degrees
    np.testing.assert_allclose(rays[cam.height // 2, cam.width // 2], [1.0, 0.0, 0.0], atol=2e-3)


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


def test_a_scan_ends_rays_without_a_return_at_the_cameras_range():
    from scopt.sensors import simulate_scan

    camera = DepthCamera.looking_at([-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], width=40, height=30, max_range=3.0)
    scan = simulate_scan([(Box((0.2, 0.2, 0.2)), np.eye(4))], [camera])
    assert len(scan.points) == 40 * 30 and scan.returned.any() and not scan.returned.all()
    np.testing.assert_allclose(scan.hits[:, 0], -0.1, atol=1e-9)  # the near face
    far = np.linalg.norm(scan.points[~scan.returned] - camera.pose[:3, 3], axis=1)
    np.testing.assert_allclose(far, 3.0)
    np.testing.assert_array_equal(simulate_cloud([(Box((0.2, 0.2, 0.2)), np.eye(4))], [camera]), scan.hits)


def occluded_scene():
    """A camera on -x sees a front box; a second box hides in its shadow, never seen."""
    from scopt.sensors import simulate_scan

    front = scopt.Obstacle.at("front", Box((0.1, 0.24, 0.24)), position=(0.0, 0.0, 0.0))
    hidden = scopt.Obstacle.at("hidden", Box((0.06, 0.16, 0.16)), position=(0.16, 0.0, 0.0))
    camera = DepthCamera.looking_at([-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], width=160, height=120)
    return front, hidden, simulate_scan([(o.shape, o.pose) for o in (front, hidden)], [camera])


def test_unknown_cells_are_the_ones_no_ray_crossed_inside_the_bounds():
    from scopt.sensors import unknown_points

    r = 0.01
    _, hidden, scan = occluded_scene()
    assert not np.any(scan.hits[:, 0] > 0.0)  # the hidden box was never seen
    bounds = np.array([[-0.2, -0.4, -0.2], [0.3, 0.4, 0.2]])
    unknown = unknown_points(scan.points, scan.origins, r, bounds, returned=scan.returned)
    cells = {tuple(c) for c in np.floor(unknown / r).astype(int)}
    assert np.all((unknown > bounds[0]) & (unknown < bounds[1]))  # the cells meeting the bounds (on the grid)
    # every cell of the hidden box is unknown; none of the seen face's cells, nor the open
    # space in front of the box, nor beside it, where rays with no return passed
    inside = hidden.pose[:3, 3] + np.stack(np.meshgrid(*[np.arange(-0.025, 0.026, 0.01)] + 2 * [
        np.arange(-0.075, 0.076, 0.01)], indexing="ij"), -1).reshape(-1, 3)
    assert all(tuple(c) in cells for c in np.floor(inside / r).astype(int))
    assert not cells & {tuple(c) for c in np.floor(scan.hits / r).astype(int)}
    assert not np.any((unknown[:, 0] < -0.07) & (np.abs(unknown[:, 1]) < 0.1) & (np.abs(unknown[:, 2]) < 0.1))
    assert not np.any((np.abs(unknown[:, 0] - 0.16) < 0.05) & (np.abs(unknown[:, 1]) > 0.25)
                      & (np.abs(unknown[:, 2]) < 0.1))
    # a ray without a return that is counted as a hit leaves its end's cells unknown no more
    # than before, and occupies them: none of them is reported unknown
    as_hits = unknown_points(scan.points, scan.origins, r, bounds)
    assert len(as_hits) >= len(unknown)
    # rays that see through their point (the robot's shadow, if the caller says so) carve behind it
    through = unknown_points(scan.points, scan.origins, r, bounds, occupied=~scan.returned | (scan.points[:, 0] > 1),
                             returned=scan.returned, see_through=scan.returned)
    assert len(through) < 0.2 * len(unknown)
    # ... but for the cells within `near` of an obstacle cell: the seen face's back stays unknown
    kept = unknown_points(scan.points, scan.origins, r, bounds, returned=scan.returned, see_through=scan.returned,
                          near=0.01)
    kept_cells = {tuple(c) for c in np.floor(kept / r).astype(int)}
    seen = np.floor(scan.hits / r).astype(int)
    face = int(seen[(seen[:, 1] == 0) & (seen[:, 2] == 0), 0].max())  # the seen face's cell on the axis
    assert (face + 1, 0, 0) in kept_cells and (face + 3, 0, 0) not in kept_cells and len(kept) < 0.5 * len(unknown)
    # a shadow band: the unknown cells within `depth` behind a seen point, along its ray
    band = unknown_points(scan.points, scan.origins, r, bounds, returned=scan.returned, depth=0.1)
    banded = {tuple(c) for c in np.floor(band / r).astype(int)}
    assert banded < cells and (3, 0, 0) in banded  # inside the front box, 8.5 cm behind its seen face
    assert not any(tuple(c) in banded for c in np.floor(inside / r).astype(int))  # 18 cm and more behind it
    deeper = unknown_points(scan.points, scan.origins, r, bounds, returned=scan.returned, depth=0.3)
    assert all(tuple(c) in {tuple(c) for c in np.floor(deeper / r).astype(int)} for c in np.floor(inside / r).astype(int))
    with pytest.raises(ModelError, match="depth"):
        unknown_points(scan.points, scan.origins, r, bounds, depth=-0.1)
    with pytest.raises(ModelError, match="bounds"):
        unknown_points(scan.points, scan.origins, r, bounds[::-1])
    with pytest.raises(ModelError, match="returned has 3 entries"):
        unknown_points(scan.points, scan.origins, r, bounds, returned=[True, False, True])


def test_a_plan_avoids_an_occluded_box_when_unknown_space_is_occupied(tmp_path):
    # A sphere on a gantry crosses the space behind a box that the camera saw; a second box
    # hides there. With only a cell of fill next to the seen cells the plan goes straight
    # through the hidden box; with the unknown space occupied it goes around, and the dense
    # check against the true boxes passes.
    from robots_for_tests import write_gantry

    from scopt.sensors import unknown_points, unseen_points

    robot = scopt.load_robot(write_gantry(tmp_path, '<sphere radius="0.03"/>'))
    r = 0.01
    front, hidden, scan = occluded_scene()
    start, goal = np.array([0.16, -0.3, 0.0]), np.array([0.16, 0.3, 0.0])
    truth = scopt.Problem(robot, scopt.CollisionWorld(robot, [front, hidden]), start, goal)
    near = unseen_points(scan.hits, scan.origins[scan.returned], r, r)
    unknown = unknown_points(scan.points, scan.origins, r, [[-0.2, -0.4, -0.2], [0.3, 0.4, 0.2]],
                             returned=scan.returned)
    checks = []
    for fill in (near, unknown):
        cloud = scopt.PointCloud(np.concatenate([scan.hits, fill]), r, "sensed")
        result = scopt.plan(scopt.Problem(robot, scopt.CollisionWorld(robot, [cloud]), start, goal))
        assert result.success  # both are valid against what they were given
        checks.append(scopt.validate(truth, result.positions))
    assert not checks[0].valid and checks[0].min_distance < -0.03 and "hidden" in checks[0].min_distance_pair
    assert checks[1].valid and checks[1].min_distance > 0
