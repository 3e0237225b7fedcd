"""Point-cloud obstacles: voxel merging, box fitting, distances and gradients against a cloud,
the self filter, scene files, and a plan around a sensed box that is valid against the box."""

import numpy as np
import pytest
import yaml
from robots_for_tests import write_gantry

import scopt
from scopt import Box, CollisionWorld, Obstacle, PointCloud
from scopt.errors import ModelError, SceneError
from scopt.point_cloud import MIN_THICKNESS, cloud_boxes, merge_cells, voxel_cells
from scopt.sensors import DepthCamera, simulate_cloud


def box_surface_points(size, centre, spacing, rng=None):
    """Points on the surface of an axis-aligned box (size (3,), centre (3,)) about `spacing` apart."""
    half = np.asarray(size) / 2
    pts = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        gu = np.arange(-half[u], half[u] + 1e-9, spacing)
        gv = np.arange(-half[v], half[v] + 1e-9, spacing)
        U, V = np.meshgrid(gu, gv)
        for sign in (-1, 1):
            p = np.zeros((U.size, 3))
            p[:, u], p[:, v], p[:, axis] = U.ravel(), V.ravel(), sign * half[axis]
            pts.append(p)
    return np.concatenate(pts) + centre


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_merged_boxes_cover_exactly_the_occupied_cells(seed):
    rng = np.random.default_rng(seed)
    occupied = rng.random((12, 10, 8)) < 0.4
    occupied[2:9, 1:7, 3:6] = True  # a solid block, which should merge into few boxes
    cells = np.argwhere(occupied) - [5, 3, 2]  # negative indices too
    lo, hi = merge_cells(cells)
    cover = np.zeros((12, 10, 8), dtype=int)
    for a, b in zip(lo + [5, 3, 2], hi + [5, 3, 2]):
        assert np.all(a >= 0) and np.all(b <= cover.shape)  # never beyond the grid of occupied cells
        cover[a[0]:b[0], a[1]:b[1], a[2]:b[2]] += 1
    assert np.array_equal(cover, occupied.astype(int))  # every occupied cell once, no free cell
    assert len(lo) < 0.6 * len(cells)


@pytest.mark.parametrize("fit", ["points", "cells"])
def test_fitted_boxes_hold_every_point_and_stay_in_their_cells(fit):
    rng = np.random.default_rng(4)
    points = np.concatenate([rng.uniform(-0.1, 0.1, (400, 3)), box_surface_points((0.3, 0.2, 0.1), [0.3, 0, 0], 0.004)])
    r = 0.02
    boxes = cloud_boxes(points, r, fit)
    inside = np.zeros(len(points), dtype=bool)
    for lo, hi in boxes:
        inside |= np.all((points >= lo - 1e-12) & (points <= hi + 1e-12), axis=1)
    assert inside.all()
    assert np.all(boxes[:, 1] - boxes[:, 0] >= MIN_THICKNESS - 1e-12)
    # Every box lies inside occupied cells: sample each box and look its samples' cells up.
    cells = {tuple(c) for c in voxel_cells(points, r)[0]}
    for lo, hi in boxes:
        t = rng.random((30, 3))
        samples = lo + t * (hi - lo) * (1 - 1e-9)
        assert all(tuple(c) in cells for c in np.floor(samples / r).astype(int))


def test_cloud_input_errors():
    with pytest.raises(ModelError, match=r"\(P, 3\)"):
        PointCloud(np.zeros((5, 2)))
    with pytest.raises(ModelError, match="resolution"):
        PointCloud(np.zeros((5, 3)), resolution=0.0)
    with pytest.raises(ModelError, match="fit"):
        PointCloud(np.zeros((5, 3)), fit="hull")
    with pytest.raises(ModelError, match="mm"):
        PointCloud(np.full((5, 3), 5000.0))
    with pytest.raises(ModelError, match="rigid"):
        PointCloud(np.zeros((5, 3)), sensor_pose=np.diag([2.0, 1, 1, 1]))
    cloud = PointCloud(np.array([[0.0, 0, 0], [np.nan, 0, 0], [0.1, 0, 0]]))
    assert len(cloud.points) == 2  # no-return pixels are dropped


def test_sensor_pose_places_a_camera_frame_cloud():
    T = scopt.pose_matrix((1.0, 2.0, 0.5), (0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)))
    local = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    cloud = PointCloud(local, sensor_pose=T)
    np.testing.assert_allclose(cloud.points, [[1.0, 3.0, 0.5], [0.0, 2.0, 0.5]], atol=1e-12)


def gantry(tmp_path, geometry):
    return scopt.load_robot(write_gantry(tmp_path, geometry))


def cloud_world(tmp_path, geometry='<box size="0.1 0.08 0.06"/>', resolution=0.01):
    robot = gantry(tmp_path, geometry)
    points = box_surface_points((0.4, 0.3, 0.2), np.zeros(3), 0.004)
    cloud = PointCloud(points, resolution, "sensed")
    return robot, CollisionWorld(robot, [cloud])


@pytest.mark.parametrize("q", [[0.32, 0.05, 0.02], [0.0, 0.02, 0.2], [0.24, 0.1, 0.03], [0.1, 0.05, 0.11]])
def test_cloud_distance_gradient_matches_finite_differences(tmp_path, q):
    # Separated, just apart, penetrating a side and a top: the smallest distance over the
    # cloud's boxes has the reported normal as its gradient (a gantry: J = identity).
    _, world = cloud_world(tmp_path)
    q = np.array(q)

    def nearest(qq):
        c = world.distances(qq, query_distance=0.5, self_collision=False)
        i = int(np.argmin(c.distance))
        return c.distance[i], c.normal[i]

    _, n = nearest(q)
    eps = 1e-5
    grad = np.array([(nearest(q + e)[0] - nearest(q - e)[0]) / (2 * eps) for e in np.eye(3) * eps])
    np.testing.assert_allclose(grad, n, atol=1e-3)
    assert abs(np.linalg.norm(n) - 1) < 1e-9


def test_cloud_penetration_has_depth_and_points_out(tmp_path):
    # A body pushed 3 cm through the sensed wall at x = 0.2: the boxes' own penetration gives
    # a negative distance whose normal leads back out (FCL's octree answers -1, no direction).
    _, world = cloud_world(tmp_path)
    c = world.distances([0.23, 0.0, 0.0], query_distance=0.1, self_collision=False)
    i = int(np.argmin(c.distance))
    assert c.distance[i] < -0.01
    assert c.normal[i] @ [1.0, 0.0, 0.0] > 0.99


def test_swept_cloud_distance_gradient_matches_finite_differences(tmp_path):
    _, world = cloud_world(tmp_path)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(6):
        a = np.array([0.33, 0.0, 0.0]) + rng.normal(size=3) * [0.02, 0.05, 0.05]
        Q = np.stack([a, a + rng.normal(size=3) * 0.05])

        def nearest(QQ):
            s = world.swept_distances(QQ, 0.3)
            i = int(np.argmin(s.distance))
            return s.distance[i], i, s

        _, i, s = nearest(Q)
        grad = np.concatenate([s.alpha[i] * s.normal[i], (1 - s.alpha[i]) * s.normal[i]])  # J = identity
        direction = rng.normal(size=6)
        direction /= np.linalg.norm(direction)
        eps = 1e-5
        fd = (nearest(Q + eps * direction.reshape(2, 3))[0] - nearest(Q - eps * direction.reshape(2, 3))[0]) / (2 * eps)
        assert fd == pytest.approx(grad @ direction, abs=1e-3)
        checked += 1
    assert checked == 6


def test_allowed_pair_naming_a_cloud_allows_its_boxes(tmp_path):
    robot = gantry(tmp_path, '<sphere radius="0.05"/>')
    cloud = PointCloud(box_surface_points((0.2, 0.2, 0.2), np.zeros(3), 0.01), 0.02, "sensed")
    assert len(CollisionWorld(robot, [cloud]).world_pairs) > 1
    assert len(CollisionWorld(robot, [cloud], allowed_pairs=[("body", "sensed")]).world_pairs) == 0


def test_allowed_pairs_leave_out_exactly_the_named_obstacles_and_boxes():
    panda = scopt.load_robot("panda")
    cloud = PointCloud(box_surface_points((0.2, 0.2, 0.2), np.array([0.5, 0.0, 0.3]), 0.01), 0.02, "sensed")
    table = Obstacle.at("table", Box((1.0, 1.0, 0.05)), position=(0.5, 0.0, -0.1))
    whole = CollisionWorld(panda, [table, cloud])
    finger = "panda_rightfinger"
    allowed = [(finger, "sensed/3"), ("panda_link3", "table"), ("panda_link5", "sensed")]
    world = CollisionWorld(panda, [table, cloud], allowed_pairs=allowed)
    names = [o.name for o in whole.obstacles]
    link = {b: panda.collision_bodies[b].link for b in range(len(panda.collision_bodies))}

    def left_out(b, o):
        return ((link[b] == finger and names[o] == "sensed/3") or (link[b] == "panda_link3" and names[o] == "table")
                or (link[b] == "panda_link5" and o > 0))

    want = [[b, o] for b, o in whole.world_pairs.tolist() if not left_out(b, o)]
    assert len(want) < len(whole.world_pairs)
    assert world.world_pairs.tolist() == want  # the rest, in body then obstacle order


def test_self_filter_removes_the_robot_and_keeps_the_rest():
    panda = scopt.load_robot("panda")
    q = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    frames = panda.kinematics(q[None]).frames[0]
    on_robot = []
    for body in panda.collision_bodies:
        T = frames[body.link_index] @ body.origin
        v = np.asarray(body.shape.hull_points())
        on_robot.append(v @ T[:3, :3].T + T[:3, 3])
    on_robot = np.concatenate(on_robot)
    table = box_surface_points((0.6, 0.6, 0.02), [0.5, 0.0, -0.05], 0.01)  # 4 cm below the base's bottom
    cloud = PointCloud(np.concatenate([on_robot, table]), 0.01)
    kept = cloud.without_robot(panda, q, padding=0.02).points
    assert len(kept) == len(table)
    np.testing.assert_array_equal(kept, table)


def test_a_plan_around_a_sensed_box_is_valid_against_the_box(tmp_path):
    # A sphere on a gantry passes a box that two cameras saw; the plan, made against the
    # cloud alone, is checked densely against the true box.
    robot = gantry(tmp_path, '<sphere radius="0.05"/>')
    truth = Obstacle.at("block", Box((0.1, 0.2, 0.2)), position=(0.0, 0.0, 0.0))
    cameras = [DepthCamera.looking_at([-1.0, y, 0.6], [0, 0, 0], width=120, height=90) for y in (-0.8, 0.8)]
    points = simulate_cloud([(truth.shape, truth.pose)], cameras + [DepthCamera.looking_at(
        [1.0, 0.0, 0.6], [0, 0, 0], width=120, height=90)])
    cloud = PointCloud(points, 0.01, "sensed")
    start, goal = np.array([-0.2, 0.08, 0.05]), np.array([0.2, 0.12, 0.0])
    sensed = scopt.Problem(robot, CollisionWorld(robot, [cloud]), start, goal)
    result = scopt.plan(sensed)
    assert result.success
    true_problem = scopt.Problem(robot, CollisionWorld(robot, [truth]), start, goal)
    report = scopt.validate(true_problem, result.positions)
    assert report.valid and report.min_distance > 0


def test_native_scene_point_cloud_entry(tmp_path):
    points = box_surface_points((0.2, 0.2, 0.2), np.zeros(3), 0.01)
    np.save(tmp_path / "cloud.npy", points)
    scene = {"robot": "panda", "start": [0, -0.785, 0, -2.356, 0, 1.571, 0.785],
             "goal": [0.5, -0.785, 0, -2.356, 0, 1.571, 0.785],
             "obstacles": [{"name": "sensed", "type": "point_cloud", "file": "cloud.npy", "resolution": 0.02,
                            "position": [0.6, 0.0, 0.3], "self_filter_padding": 0.01}]}
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(scene))
    problem = scopt.load_scene(path)
    boxes = problem.world.obstacles
    assert len(boxes) > 1 and all(o.name.startswith("sensed/") for o in boxes)
    lo = np.min([o.pose[:3, 3] - np.array(o.shape.size) / 2 for o in boxes], axis=0)
    # placed by the sensor pose; whole cells (the default fit) reach down to the grid's cell walls
    assert np.all(lo <= np.array([0.5, -0.1, 0.2]) + 1e-9) and np.all(lo > np.array([0.5, -0.1, 0.2]) - 0.02 - 1e-9)
    scene["obstacles"][0]["resolution"] = 0.0001
    path.write_text(yaml.safe_dump(scene))
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.resolution"):
        scopt.load_scene(path)
    scene["obstacles"][0]["resolution"] = 0.02
    scene["obstacles"][0]["file"] = "missing.ply"
    path.write_text(yaml.safe_dump(scene))
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.file.*missing\.ply"):
        scopt.load_scene(path)


def test_clustered_prefilter_selects_what_the_dense_one_does(tmp_path):
    # Many obstacles are bounded through clusters first; below the limit the bounds are the
    # dense ones exactly, above it they stay lower bounds (never above the dense bound).
    robot = gantry(tmp_path, '<sphere radius="0.03"/>')
    rng = np.random.default_rng(7)
    noisy = box_surface_points((0.4, 0.3, 0.2), np.zeros(3), 0.01) + rng.normal(0, 0.004, (1, 3))
    noisy = noisy + rng.normal(0, 0.004, noisy.shape)
    world = CollisionWorld(robot, [PointCloud(noisy, 0.01)])
    assert world._clusters is not None and len(world.obstacles) > 500
    centres = rng.uniform(-0.35, 0.35, (50, 1, 3))
    clustered = world._world_gap(centres, limit=0.05)
    clusters, world._clusters = world._clusters, None
    dense = world._world_gap(centres)
    world._clusters = clusters
    near = dense < 0.05
    assert near.sum() > 50 and (~near).sum() > 50
    np.testing.assert_array_equal(clustered[near], dense[near])
    assert np.all(clustered[~near] <= dense[~near] + 1e-12)  # the two transform orders differ in the last bit
    assert np.array_equal(clustered < 0.05, near)


def test_shipped_cloud_scene_loads_self_filtered_with_free_endpoints():
    from conftest import SCENES

    problem = scopt.load_scene(SCENES / "cloud_tabletop.yaml")
    from scopt.point_cloud import robot_mask

    raw = scopt.read_point_file(SCENES / "cloud_tabletop.ply")
    on_robot = robot_mask(problem.robot, problem.start, raw, padding=0.03)
    assert 1000 < on_robot.sum() < len(raw) / 2  # the cameras saw the robot, and the scene drops those points
    assert all(o.name.startswith("sensed/") for o in problem.world.obstacles)
    for q in (problem.start, problem.goal):  # the goal's link5 is 14 mm from the true cereal box, 4 mm from its boxes
        assert problem.world.is_collision_free(q, margin=0.003)[0]


def test_a_sparsely_sampled_tilted_plane_has_no_gaps_between_its_boxes():
    # Points 5 mm apart on a plane tilted about two axes: every point of the plane between
    # them (sampled at 1 mm, away from the patch's rim) lies in a box or, where the plane
    # clips the corner of a cell no sample fell in, within half the sample spacing of one.
    R = scopt.pose_matrix((0, 0, 0), (0.2, 0.3, 0.1, 0.93))[:3, :3]

    def plane(step):
        u = np.arange(-0.1, 0.1 + 1e-9, step)
        U, V = np.meshgrid(u, u)
        return np.column_stack([U.ravel(), V.ravel(), np.zeros(U.size)]) @ R.T

    boxes = cloud_boxes(plane(0.005), 0.01)
    dense = plane(0.001)
    local = dense @ R
    dense = dense[np.all(np.abs(local[:, :2]) < 0.095, axis=1)]
    gap = np.min([np.linalg.norm(dense - np.clip(dense, lo, hi), axis=1) for lo, hi in boxes], axis=0)
    assert np.mean(gap == 0) > 0.95 and gap.max() < 0.0025


def test_unique_rows_is_numpys_row_unique():
    from scopt.point_cloud import unique_rows

    rng = np.random.default_rng(3)
    for rows in (rng.integers(-40, 40, (5000, 3)), rng.integers(-3, 3, (200, 3)) * 10 ** 6,
                 np.array([[2 ** 40, -2 ** 40, 5], [-2 ** 40, 2 ** 40, 5], [2 ** 40, -2 ** 40, 5]])):
        want_rows, want_inverse = np.unique(rows, axis=0, return_inverse=True)
        got_rows, got_inverse = unique_rows(rows)
        np.testing.assert_array_equal(got_rows, want_rows)
        np.testing.assert_array_equal(got_inverse, want_inverse.reshape(-1))


def test_merge_cells_order_is_lexsorts():
    from scopt.point_cloud import _lexicographic_order

    rng = np.random.default_rng(4)
    for scale in (1, 10 ** 5):
        rows = np.unique(rng.integers(-50, 50, (3000, 5)) * scale, axis=0)
        rows = rows[rng.permutation(len(rows))]
        fields = tuple(rows.T)
        np.testing.assert_array_equal(_lexicographic_order(fields), np.lexsort(fields[::-1]))
