"""Signed distances against analytic answers; swept and self-collision queries."""

import numpy as np
import pytest
from robots_for_tests import write_gantry

import scopt
from scopt import Box, Capsule, CollisionWorld, Obstacle, Sphere


def gantry(tmp_path, geometry):
    return scopt.load_robot(write_gantry(tmp_path, geometry))


def single_pair(world, q):
    c = world.distances(q)
    assert len(c) == 1
    return c


def check_contact(c, expected, on_robot, on_other):
    assert c.distance[0] == pytest.approx(expected, abs=1e-5)
    assert np.linalg.norm(c.normal[0]) == pytest.approx(1.0, abs=1e-9)
    assert on_robot(c.point[0]) == pytest.approx(0.0, abs=1e-5)
    assert on_other(c.other_point[0]) == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize("z", [1.0, 0.35, 0.25])  # separated, separated, penetrating
def test_sphere_sphere(tmp_path, z):
    robot = gantry(tmp_path, '<sphere radius="0.1"/>')
    world = CollisionWorld(robot, [Obstacle("ball", Sphere(0.2))])
    c = single_pair(world, [0.0, 0.0, z])
    centre = np.array([0, 0, z])
    check_contact(c, z - 0.3, lambda p: np.linalg.norm(p - centre) - 0.1, lambda p: np.linalg.norm(p) - 0.2)
    assert np.allclose(c.normal[0], [0, 0, 1], atol=2e-3)  # from the obstacle to the robot (GJK on curved shapes: ~1e-3)


def box_surface(p, centre, half):
    """Signed distance of p to an axis-aligned box (0 on its surface)."""
    d = np.abs(p - centre) - half
    return np.linalg.norm(np.maximum(d, 0)) + min(d.max(), 0)


@pytest.mark.parametrize("q, expected", [([0.0, 0.0, 0.9], 0.3), ([0.7, 0.0, 0.8], np.hypot(0.2, 0.3) - 0.1),
                                         ([0.1, 0.2, 0.55], -0.05)])
def test_sphere_box(tmp_path, q, expected):
    robot = gantry(tmp_path, '<sphere radius="0.1"/>')
    box = Obstacle.at("table", Box((1.0, 1.0, 1.0)), position=(0, 0, 0))
    world = CollisionWorld(robot, [box])
    c = single_pair(world, q)
    check_contact(c, expected, lambda p: np.linalg.norm(p - np.array(q)) - 0.1,
                  lambda p: box_surface(p, np.zeros(3), np.full(3, 0.5)))
    # the normal is the gradient of the distance with respect to the robot's position
    eps = 1e-3  # FCL distances carry ~1e-8 m of noise: keep the step well above it
    grad = [(world.distances(np.add(q, dq)).distance[0] - world.distances(np.subtract(q, dq)).distance[0]) / (2 * eps)
            for dq in np.eye(3) * eps]
    assert np.allclose(grad, c.normal[0], atol=2e-3)


@pytest.mark.parametrize("height, expected", [(1.0, 0.1), (0.85, -0.05)])
def test_capsule_box_rotated(tmp_path, height, expected):
    # Capsule of radius 0.05 and length 0.4 along z, lying on its side over a rotated box.
    robot = gantry(tmp_path, '<capsule radius="0.05" length="0.4"/>')
    yaw = np.pi / 5
    box = Obstacle.at("slab", Box((2.0, 2.0, 1.3)), position=(0, 0, 0), quaternion_xyzw=(0, 0, np.sin(yaw / 2), np.cos(yaw / 2)))
    world = CollisionWorld(robot, [box])
    # Box top at z = 0.65; the capsule stands upright: its lowest point is height - 0.25.
    c = single_pair(world, [0.1, -0.2, height])
    assert c.distance[0] == pytest.approx(expected, abs=1e-5)
    assert np.allclose(c.normal[0], [0, 0, 1], atol=1e-4)
    assert c.other_point[0][2] == pytest.approx(0.65, abs=1e-5)


def test_query_distance_filters_pairs(tmp_path):
    robot = gantry(tmp_path, '<sphere radius="0.1"/>')
    obstacles = [Obstacle.at(f"s{i}", Sphere(0.1), position=(i, 0, 0)) for i in range(5)]
    world = CollisionWorld(robot, obstacles)
    world.exact_calls = 0
    c = world.distances([0.0, 0.0, 0.5], query_distance=0.4)
    assert len(c) == 1 and world.describe_pair(c, 0) == "body - s0"
    assert world.exact_calls == 1  # the bounding volumes rule out the far spheres without FCL


def test_trajectory_query_reports_each_waypoint(tmp_path):
    robot = gantry(tmp_path, '<sphere radius="0.1"/>')
    world = CollisionWorld(robot, [Obstacle("ball", Sphere(0.2))])
    Q = np.array([[0, 0, z] for z in (0.35, 0.5, 0.9, 5.0)])
    c = world.distances(Q, query_distance=0.5)
    assert sorted(c.config.tolist()) == [0, 1]  # 0.6 m and 4.7 m are beyond the query distance
    assert np.allclose(np.sort(c.distance), [0.05, 0.2], atol=1e-5)


def test_swept_query_detects_a_thin_wall_between_waypoints(tmp_path):
    robot = gantry(tmp_path, '<box size="0.05 0.05 0.05"/>')
    wall = Obstacle.at("wall", Box((0.01, 2.0, 2.0)), position=(0.0, 0, 0))
    world = CollisionWorld(robot, [wall])
    Q = np.array([[-0.3, 0.0, 0.0], [0.3, 0.0, 0.0]])
    assert np.all(world.distances(Q).distance > 0.2)  # both waypoints are clear
    swept = world.swept_distances(Q)
    assert len(swept) == 1 and swept.distance[0] < 0
    assert 0.0 <= swept.alpha[0] <= 1.0


def test_swept_alpha_points_to_the_nearer_waypoint(tmp_path):
    robot = gantry(tmp_path, '<box size="0.05 0.05 0.05"/>')
    wall = Obstacle.at("wall", Box((0.01, 2.0, 2.0)), position=(0.0, 0, 0))
    world = CollisionWorld(robot, [wall])
    # Moving parallel to the wall, first near it, then away from it.
    Q = np.array([[-0.1, -0.2, 0.0], [-0.4, 0.2, 0.0]])
    s = world.swept_distances(Q)
    assert s.distance[0] == pytest.approx(0.1 - 0.025 - 0.005, abs=1e-5)
    assert s.alpha[0] == pytest.approx(1.0)


def test_swept_sphere_is_an_exact_capsule(tmp_path):
    robot = gantry(tmp_path, '<sphere radius="0.1"/>')
    world = CollisionWorld(robot, [Obstacle.at("ball", Sphere(0.1), position=(0, 0.3, 0))])
    s = world.swept_distances(np.array([[-1.0, 0, 0], [1.0, 0, 0]]))
    assert s.distance[0] == pytest.approx(0.1, abs=1e-5)
    assert s.alpha[0] == pytest.approx(0.5, abs=1e-5)


@pytest.fixture(scope="module")
def panda():
    return scopt.load_robot("panda")


def test_panda_ready_pose_is_free_and_folded_pose_self_collides(panda):
    world = CollisionWorld(panda, [])
    ready = [panda.group_states["ready"][j] for j in panda.joint_names]
    assert world.is_collision_free(ready)[0]
    folded = [0.0, 0.3, 0.0, -3.0, 0.0, 0.3, 0.785]  # forearm folded back onto the upper arm / base
    c = world.distances(folded, query_distance=0.0)
    assert len(c) and c.distance.min() < 0
    assert np.all(c.other_body >= 0)  # self pairs only: there are no obstacles


def test_distance_gradient_is_normal_times_jacobian(panda):
    # d(signed distance)/dq = n^T J(witness) (n^T (J_a - J_b) for a self pair) against central
    # differences, for every pair within 15 cm of a folded Panda among tilted boards and a table
    # (polytopes: FCL's distances on them carry no GJK noise at this step).
    obstacles = [Obstacle.at("table", Box((1.0, 1.0, 0.05)), position=(0.5, 0.0, 0.05)),
                 Obstacle.at("board", Box((0.3, 0.4, 0.02)), position=(0.35, 0.15, 0.45),
                             quaternion_xyzw=(0.1, 0.2, 0.0, 0.97)),
                 Obstacle.at("wall", Box((0.02, 0.6, 0.8)), position=(0.2, -0.3, 0.4),
                             quaternion_xyzw=(0.0, 0.0, 0.38, 0.92))]
    world = CollisionWorld(panda, obstacles)
    q = np.array([0.0, 0.3, 0.0, -2.9, 0.0, 0.6, 0.785])
    c = world.distances(q, query_distance=0.15)
    kinds = {(c.obstacle[i] >= 0) for i in range(len(c))}
    assert len(c) > 20 and kinds == {True, False}  # world and self pairs
    kin = panda.kinematics(q)
    link = np.array([b.link_index for b in panda.collision_bodies])

    def pair_distances(qq):
        cc = world.distances(qq, query_distance=np.inf)
        return {(cc.body[i], cc.other_body[i], cc.obstacle[i]): cc.distance[i] for i in range(len(cc))}

    eps = 1e-4
    plus = [pair_distances(q + e) for e in np.eye(panda.dof) * eps]
    minus = [pair_distances(q - e) for e in np.eye(panda.dof) * eps]
    moving = 0
    for i in range(len(c)):
        key = (c.body[i], c.other_body[i], c.obstacle[i])
        J = kin.point_jacobians([0], [link[c.body[i]]], [c.point[i]])[0]
        if c.other_body[i] >= 0:
            J = J - kin.point_jacobians([0], [link[c.other_body[i]]], [c.other_point[i]])[0]
        analytic = c.normal[i] @ J
        numeric = np.array([(p[key] - m[key]) / (2 * eps) for p, m in zip(plus, minus)])
        np.testing.assert_allclose(analytic, numeric, atol=2e-3, err_msg=world.describe_pair(c, i))
        moving += np.abs(numeric).max() > 0.05
    assert moving > 20  # the test is not passed by pairs that do not move


@pytest.mark.parametrize("shape", [Box((0.3, 0.2, 0.5)), Sphere(0.15), scopt.Cylinder(0.1, 0.4), Capsule(0.08, 0.3)])
def test_exact_sphere_distances_agree_with_fcl(tmp_path, shape):
    # Sphere-vs-primitive pairs are computed in closed form; FCL's GJK must agree to its tolerance.
    import fcl

    robot = gantry(tmp_path, '<sphere radius="0.05"/>')
    pose = scopt.pose_matrix((0.1, -0.2, 0.3), (0.2, -0.1, 0.3, 0.9))
    world = CollisionWorld(robot, [Obstacle("o", shape, pose)])
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    obstacle = fcl.CollisionObject(shape.to_fcl(), fcl.Transform(pose[:3, :3], pose[:3, 3]))
    rng = np.random.default_rng(5)
    for q in rng.uniform(-0.5, 0.5, size=(40, 3)) + pose[:3, 3]:
        c = world.distances(q)
        ball = fcl.CollisionObject(fcl.Sphere(0.05), fcl.Transform(np.eye(3), q))
        d_fcl = fcl.distance(ball, obstacle, request, fcl.DistanceResult())
        assert c.distance[0] == pytest.approx(d_fcl, abs=3e-4)  # GJK on two curved shapes: ~1e-4
        assert np.linalg.norm(c.point[0] - q) == pytest.approx(0.05)  # the witness is on the sphere
        assert np.linalg.norm(c.normal[0]) == pytest.approx(1.0)
        # the normal is the gradient of the distance in the sphere's position
        eps = 1e-6
        grad = [(world.distances(q + e).distance[0] - world.distances(q - e).distance[0]) / (2 * eps) for e in np.eye(3) * eps]
        assert np.allclose(grad, c.normal[0], atol=1e-5)


def _random_rotation(rng, scale):
    w = rng.normal(size=3) * scale
    theta = np.linalg.norm(w)
    k = w / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def test_faceless_convex_matches_the_triangulated_hull(panda):
    # Swept hulls go to FCL as bare point sets: GJK and EPA must give the same answer as on
    # the qhull-triangulated hull of the same points, separated and penetrating alike.
    import fcl

    from scopt.geometry import fcl_convex, fcl_convex_points, hull_triangles

    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    rng = np.random.default_rng(0)
    bodies = panda.collision_bodies
    penetrating = 0
    for _ in range(120):
        hp = bodies[rng.integers(len(bodies))].hull_points
        points = np.vstack([hp @ _random_rotation(rng, 0.3).T + rng.normal(size=3) * 0.05 for _ in range(2)])
        used, tri, _ = hull_triangles(points)
        shape = fcl.Box(*rng.uniform(0.02, 0.6, 3)) if rng.random() < 0.5 else fcl.Cylinder(rng.uniform(0.01, 0.2), 0.5)
        obstacle = fcl.CollisionObject(shape, fcl.Transform(_random_rotation(rng, 2.0), points.mean(0) + rng.normal(size=3) * 0.15))
        answers = []
        for convex in (fcl_convex(points[used], tri), fcl_convex_points(points)):
            result = fcl.DistanceResult()
            d = fcl.distance(fcl.CollisionObject(convex, fcl.Transform()), obstacle, request, result)
            answers.append((d, np.array(result.nearest_points[0])))
        assert answers[1][0] == pytest.approx(answers[0][0], abs=1e-9)
        assert np.allclose(answers[1][1], answers[0][1], atol=1e-9)
        penetrating += answers[0][0] < 0
    assert penetrating > 20


@pytest.fixture(scope="module")
def panda_shelf(panda):
    obstacles = [Obstacle.at("shelf", Box((0.6, 1.0, 0.03)), position=(0.5, 0.0, 0.45)),
                 Obstacle.at("post", scopt.Cylinder(0.03, 1.0), position=(0.35, 0.25, 0.5))]
    return CollisionWorld(panda, obstacles)


def _swept_segments(rng, count):
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = np.array([0.9, 0.3, 0.2, -1.6, 0.1, 2.0, 0.5])
    for _ in range(count):
        a = start + rng.uniform(0, 1) * (goal - start) + rng.normal(size=7) * 0.1
        yield np.stack([a, a + rng.normal(size=7) * 0.08])


@pytest.mark.parametrize("tolerance", [0.0, 1e-3])
def test_swept_answers_lie_within_the_model_tolerance_below_the_whole_hull(panda_shelf, monkeypatch, tolerance):
    # FCL sees a subset of the hull's vertices at both poses within SWEPT_MODEL_TOLERANCE of the
    # whole hull, and its answer is lowered by the tolerance (or nothing reaches FCL when the
    # discrete answer at an end is certified: the support test). Every answer must lie between
    # the distance of the whole hull of the body's exact hull vertices at both poses less the
    # tolerance and that distance (less and plus GJK's own accuracy): a conservative answer,
    # never above the truth. With 0, the whole hull's answer.
    import fcl

    import scopt.collision as collision
    from scopt.geometry import fcl_convex_points

    monkeypatch.setattr(collision, "SWEPT_MODEL_TOLERANCE", tolerance)
    world = panda_shelf.with_obstacles(panda_shelf.obstacles)  # swept subsets made with the tolerance
    rng = np.random.default_rng(1)
    checked = penetrating = lower = 0
    for Q in _swept_segments(rng, 40):
        frames = world.robot.kinematics(Q).frames
        d = world.distances_from_frames(frames, 0.05)
        s = world.swept_distances_from_frames(frames, 0.05, discrete=(d, 0.05))
        poses = world.body_poses(frames)
        for i in range(len(s)):
            b, o = s.body[i], s.obstacle[i]
            V = world._hull_models[b]
            points = np.concatenate([V @ T[:3, :3].T + T[:3, 3] for T in (poses[0, b], poses[1, b])])
            whole = fcl.distance(fcl.CollisionObject(fcl_convex_points(points), fcl.Transform()),
                                 world._obs_fcl[o], world.backend.request, fcl.DistanceResult())
            slack = 3e-4 if whole > 0 else 1e-6
            assert whole - tolerance - slack <= s.distance[i] <= whole + slack
            checked += 1
            penetrating += whole < 0
            lower += s.distance[i] < whole - slack
    assert checked > 30 and penetrating > 5
    sent = sum(len(world._swept_model(b)) if world._swept_fcl[b][0] is None else len(world._swept_fcl[b][0]) // 2
               for b in range(len(world._hull_models)))
    if tolerance:
        assert lower > 0 and sent < 0.8 * sum(len(m) for m in world._hull_models)  # fewer vertices to FCL
    else:
        assert lower == 0 and sent == sum(len(m) for m in world._hull_models)


def test_swept_query_misses_no_pair_within_its_query(panda_shelf):
    # The prefilters (bounding spheres, the discrete answers less the motion, the separation
    # along the obstacle's axes, the contact normals' separating axes) may only drop a pair
    # whose swept hull is beyond the query: every world pair whose whole hull, measured by FCL
    # directly, is within it must have its row.
    import fcl

    from scopt.geometry import fcl_convex_points

    world, query = panda_shelf, 0.05
    rng = np.random.default_rng(4)
    near = 0
    for Q in _swept_segments(rng, 40):
        frames = world.robot.kinematics(Q).frames
        d = world.distances_from_frames(frames, query)
        s = world.swept_distances_from_frames(frames, query, discrete=(d, query))
        rows = {(int(b), int(o)) for b, o in zip(s.body, s.obstacle)}
        poses = world.body_poses(frames)
        for b, o in world.world_pairs.tolist():
            if isinstance(world.robot.collision_bodies[b].shape, Sphere) or np.abs(poses[1, b] - poses[0, b]).max() < 1e-12:
                continue
            V = world._hull_models[b]
            points = np.concatenate([V @ T[:3, :3].T + T[:3, 3] for T in (poses[0, b], poses[1, b])])
            whole = fcl.distance(fcl.CollisionObject(fcl_convex_points(points), fcl.Transform()),
                                 world._obs_fcl[o], world.backend.request, fcl.DistanceResult())
            if whole < query - 1e-4:
                near += 1
                assert (b, o) in rows, (b, o, whole)
    assert near > 40


def test_remembered_self_axes_change_the_calls_not_the_rows(panda_shelf):
    # Each self pair's last separating direction is tried as a separating axis before FCL.
    # Whatever the world remembers, the rows are those of a world that remembers nothing, and
    # along a path the Panda's link5 - link7 pair (about 2.2 cm apart, just beyond the 2 cm
    # query) needs FCL at few states.
    world = panda_shelf
    rng = np.random.default_rng(5)
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    path = start + np.cumsum(rng.normal(size=(60, 7)) * 0.05, axis=0)
    frames = world.robot.kinematics(path).frames
    names = ("config", "body", "other_body", "distance", "point", "other_point", "normal")
    for query in (0.02, 0.05):
        world.forget()
        fresh = {}
        for m in range(len(path)):  # one state at a time, from nothing remembered each time
            world.forget()
            fresh[m] = world.distances_from_frames(frames[m:m + 1], 0.0, world=False, self_query_distance=query)
        world.forget()
        before = world.exact_calls
        for m in range(len(path)):  # the same states in turn: each after the last one's answers
            got = world.distances_from_frames(frames[m:m + 1], 0.0, world=False, self_query_distance=query)
            for name in names:
                np.testing.assert_array_equal(getattr(got, name), getattr(fresh[m], name))
        remembered = world.exact_calls - before
        world.forget()
        before = world.exact_calls
        for m in range(len(path)):
            world.forget()
            world.distances_from_frames(frames[m:m + 1], 0.0, world=False, self_query_distance=query)
        assert remembered < world.exact_calls - before
    bodies = world.robot.collision_bodies
    pair = next(p for p, (a, c) in enumerate(world.self_pairs.tolist())
                if {bodies[a].link, bodies[c].link} == {"panda_link5", "panda_link7"})
    assert not np.isnan(world._self_axis[pair]).any()


def test_swept_distance_gradient_matches_finite_differences(panda_shelf):
    # The swept row's gradient, alpha n^T J(q_k, p0) on q_k and (1 - alpha) n^T J(q_{k+1}, p1)
    # on q_{k+1}, against central differences of the swept distance itself, along random
    # directions of both waypoints. Against the box the contact is polytope-polytope and the
    # match is tight; against the cylinder GJK's accuracy on a curved surface (~1e-6 m) shows
    # through the difference quotient now and then.
    world = panda_shelf
    robot = world.robot
    rng = np.random.default_rng(2)
    errors = {0: [], 1: []}
    split = []
    for Q in _swept_segments(rng, 12):
        s = world.swept_distances(Q, 0.05)
        kin = robot.kinematics(Q)
        for i in range(len(s)):
            key = (s.body[i], s.obstacle[i])
            link = robot.collision_bodies[s.body[i]].link_index
            J0 = kin.point_jacobians([0], [link], s.point[i:i + 1])[0]
            J1 = kin.point_jacobians([1], [link], s.point_next[i:i + 1])[0]
            grad = np.concatenate([s.alpha[i] * s.normal[i] @ J0, (1 - s.alpha[i]) * s.normal[i] @ J1])
            direction = rng.normal(size=14)
            direction /= np.linalg.norm(direction)

            def swept(t, Q=Q, direction=direction, key=key):
                c = world.swept_distances(Q + t * direction.reshape(2, 7), 0.1)
                return c.distance[[(c.body[j], c.obstacle[j]) for j in range(len(c))].index(key)]

            eps = 1e-5
            fd = (swept(eps) - swept(-eps)) / (2 * eps)
            errors[int(s.obstacle[i])].append(abs(fd - grad @ direction))
            split.append(0.01 < s.alpha[i] < 0.99)
    assert len(errors[0]) > 20 and len(errors[1]) > 20 and sum(split) > 5
    assert max(errors[0]) < 1e-4
    assert np.median(errors[1]) < 1e-4 and np.mean(np.array(errors[1]) < 2e-3) > 0.9


@pytest.mark.parametrize("shape", [Box((0.3, 0.2, 0.5)), Sphere(0.15), scopt.Cylinder(0.1, 0.4), Capsule(0.08, 0.3),
                                   scopt.ConvexMesh.from_points(np.random.default_rng(3).normal(size=(30, 3)) * 0.1)])
def test_obstacle_support_values_are_exact(tmp_path, shape):
    # The swept prefilter's separating-axis bound needs max_x n.x over each obstacle exactly.
    robot = gantry(tmp_path, '<sphere radius="0.05"/>')
    pose = scopt.pose_matrix((0.1, -0.2, 0.3), (0.2, -0.1, 0.3, 0.9))
    world = CollisionWorld(robot, [Obstacle("o", shape, pose)])
    rng = np.random.default_rng(6)
    import fcl

    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    obstacle = fcl.CollisionObject(shape.to_fcl(), fcl.Transform(pose[:3, :3], pose[:3, 3]))
    for n in rng.normal(size=(20, 3)):
        n /= np.linalg.norm(n)
        value = world._support(0, n)
        # A far plane with normal -n touches the obstacle at its support value along n.
        far = pose[:3, 3] + 5.0 * n
        slab = fcl.CollisionObject(fcl.Box(20.0, 20.0, 0.01), fcl.Transform(_rotation_to(n), far))
        d = fcl.distance(obstacle, slab, request, fcl.DistanceResult())
        assert value == pytest.approx(far @ n - 0.005 - d, abs=2e-4)


def _rotation_to(z):
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


@pytest.mark.parametrize("shape", [scopt.Sphere(50.0), scopt.Box((100.0, 100.0, 100.0)),
                                   scopt.ConvexMesh.from_points(np.array([[x, y, z] for x in (-40, 40)
                                                                          for y in (-40, 40) for z in (-40, 40)], float))])
def test_a_robot_engulfed_by_an_obstacle_is_a_collision_found_without_fcl(shape):
    """FCL's EPA crawls on deep penetrations (a Panda link inside a 100 m sphere: 11 s a
    call; 10 m: 46 ms, and obstacles may be 100 m across); a body wholly inside an obstacle is
    answered from the obstacle's shape."""
    panda = scopt.load_robot("panda")
    world = CollisionWorld(panda, [Obstacle.at("blob", shape)])
    contacts = world.distances(np.zeros(panda.dof), query_distance=0.0, self_collision=False)
    moving = {b for b in world.body_indices if panda.moves_with_group(panda.collision_bodies[b].link)}
    assert len(contacts) == len(moving)  # every body the plan moves, reported in collision
    static = world.static_distances()  # the base (no planning joint moves it): reported apart, no EPA
    assert [name for name, _ in static] == ["panda_link0 - blob (static)"] and static[0][1] < -1.0
    assert np.all(contacts.distance < -1.0)
    assert np.allclose(np.linalg.norm(contacts.normal, axis=1), 1.0)
    assert "blob" in world.describe_pair(contacts, 0)


def test_robot_copies_share_shapes_and_fcl_geometry_safely():
    """Each problem gets a copy of the cached robot; its shapes are the same immutable values
    (read-only arrays), so their hulls and FCL geometry are built once per process: worlds of
    two copies share the geometry, and one world's death leaves the other answering the same."""
    import copy
    import gc

    from scopt.collision import _fcl_geometry
    from scopt.geometry import ConvexMesh

    panda = scopt.load_robot("panda")
    again = copy.deepcopy(panda)
    meshes = [b.shape for b in panda.collision_bodies if isinstance(b.shape, ConvexMesh)]
    assert meshes and all(a.shape is b.shape for a, b in zip(panda.collision_bodies, again.collision_bodies))
    with pytest.raises(ValueError):
        meshes[0].vertices[0, 0] = 1.0  # a shape is a value: its arrays are read-only
    table = [Obstacle.at("table", Box((1.0, 1.0, 0.05)), position=(0.5, 0.0, 0.3))]
    q = np.array([[0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8], [0.4, 0.6, 0.1, -1.5, 0.0, 2.2, 0.8]])
    first, second = CollisionWorld(panda, table), CollisionWorld(again, table)
    assert _fcl_geometry(again.collision_bodies[1].shape) is _fcl_geometry(panda.collision_bodies[1].shape)
    before = first.distances(q, query_distance=0.5)
    del first
    gc.collect()
    after = second.distances(q, query_distance=0.5)
    np.testing.assert_array_equal(before.distance, after.distance)
    np.testing.assert_array_equal(before.point, after.point)


@pytest.mark.parametrize("step", [0.01, 0.2])
def test_block_bounded_near_pairs_are_the_plain_sphere_gap_pairs(panda_shelf, step):
    """A long run of states is searched block by block (`_near_world_pairs`): the same
    (state, body, obstacle) pairs, in the same order, as the plain per-state sphere gap,
    for dense states (the blocks prune) and scattered ones (the plain fallback)."""
    world = panda_shelf
    rng = np.random.default_rng(3)
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    q = start + np.cumsum(rng.normal(size=(203, 7)) * step, axis=0)
    centres = world._sphere_centres(world.body_poses(panda_shelf.robot.kinematics(q).frames))
    for query in (0.0, 0.02, 0.1):
        want = np.nonzero(world._world_gap(centres, limit=query) < query)
        got = world._near_world_pairs(centres, query)
        assert len(want[0]) > 0 or query == 0.0
        for w, g in zip(want, got):
            np.testing.assert_array_equal(w, g)


def test_a_remembered_configuration_answers_every_query_distance_as_a_direct_query(panda_shelf):
    """Single configurations are computed at least to a few cm and remembered; a nearer query
    then takes the rows under its distance: the same rows, values and order as a direct query."""
    world = panda_shelf
    q = np.array([0.3, 0.2, 0.0, -1.8, 0.0, 2.0, 0.7])
    frames = world.robot.kinematics(q[None]).frames
    for query in (0.0, 0.01, 0.3, 0.05, np.inf, 0.001):
        want = world.distances_from_frames(frames, query)
        got = world.distances(q, query_distance=query)
        assert len(got) == len(want) and (query < 0.05 or len(got) > 0)
        for name in ("config", "body", "other_body", "obstacle", "distance", "point", "other_point", "normal"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    got.distance[:] = -1.0  # a caller's changes stay its own
    assert world.distances(q, query_distance=np.inf).distance.min() > -1.0


def _dense_path(rng, count, step=0.01):
    """A random walk of `count` Panda states, no joint moving more than `step` rad a state."""
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    return start + np.cumsum(rng.uniform(-step, step, size=(count, 7)), axis=0)


def test_travel_bounds_how_far_every_hull_point_moves(panda_shelf):
    """`_hull_motion` summed over the steps bounds each body's hull points' motion between any
    two states of a run (world frame), over one step no looser than twice the true largest
    motion; `_joint_travel`
    with the world's self-pair lever arms bounds how each self pair's distance changes."""
    from scopt.collision import _cumulative, _joint_travel

    world = panda_shelf
    q = _dense_path(np.random.default_rng(5), 60, step=0.05)
    poses = world.body_poses(world.robot.kinematics(q).frames)
    R, t = poses[..., :3, :3], poses[..., :3, 3]
    travel = _cumulative(world._hull_motion(poses[:-1], poses[1:]))
    ratios = []
    for b, body in enumerate(world.robot.collision_bodies):
        x = np.einsum("mij,pj->mpi", R[:, b], np.asarray(body.hull_points)) + t[:, b, None]  # (M, P, 3)
        for m0 in (0, 17, 40):
            moved = np.linalg.norm(x[m0 + 1:] - x[m0], axis=2).max(axis=1)
            allowed = travel[m0 + 1:, b] - travel[m0, b]
            assert np.all(moved <= allowed + 1e-12)
            ratios.append(allowed[0] / max(moved[0], 1e-12))  # one step
    assert np.median(ratios) < 2.0
    relative = _joint_travel(q, world._self_arms(np.arange(len(world.self_pairs))))
    with_fcl = world.distances_from_frames(world.robot.kinematics(q).frames, np.inf, world=False)
    for p, (a, c) in enumerate(world.self_pairs):
        rows = (with_fcl.body == a) & (with_fcl.other_body == c)
        assert rows.sum() == len(q)
        d = with_fcl.distance[rows][np.argsort(with_fcl.config[rows])]
        for m0 in (0, 17, 40):
            assert np.all(np.abs(d[m0 + 1:] - d[m0]) <= relative[m0 + 1:, p] - relative[m0, p] + 2e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_motion_bounds_leave_a_dense_query_unchanged(panda_shelf, monkeypatch, seed):
    """Along a run of states, pairs proven beyond the query by an earlier state's answer less the
    travel since are skipped: the same rows, values and order as without, with fewer FCL
    calls. The paths reach the shelf, so rows near and below zero are among them."""
    from scopt import collision
    from scopt.validate import interpolate

    world = panda_shelf
    rng = np.random.default_rng(seed)
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    waypoints = start + np.cumsum(rng.normal(size=(8, 7)) * 0.15, axis=0)
    waypoints[4:] += np.array([0.6, 0.9, 0.0, 0.6, 0.0, 0.4, 0.0])  # down onto the shelf
    q = interpolate(waypoints, 0.003)[0]  # as the dense check makes its states at a fine resolution
    frames = world.robot.kinematics(q).frames
    seen_contact = False
    calls = {}
    for query, self_query in ((0.02, 0.02), (0.1, 0.05), (0.0, 0.0)):
        got = {}
        for on in (False, True):
            monkeypatch.setattr(collision, "_MOTION_BOUNDS", on)
            world.forget()  # the calls of each run from the same start
            before = world.exact_calls
            got[on] = world.distances_from_frames(frames, query, self_query_distance=self_query, path_positions=q)
            calls[query, on] = world.exact_calls - before
        for name in ("config", "body", "other_body", "obstacle", "distance", "point", "other_point", "normal"):
            np.testing.assert_array_equal(getattr(got[True], name), getattr(got[False], name))
        seen_contact |= bool(len(got[True]) and got[True].distance.min() < 0.005)
    assert seen_contact
    assert calls[0.02, True] < calls[0.02, False] and calls[0.1, True] < calls[0.1, False]


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("along", [False, True])
def test_state_minimum_keeps_each_states_smallest_distance(panda_shelf, seed, along):
    """The dense check's query (`state_minimum`): each state's smallest distance, its sign and
    its pair the same as when every pair is measured (world and self pairs), with fewer FCL
    calls; along a path (the motion bounds) too. The paths reach into the shelf."""
    from scopt.validate import interpolate

    world = panda_shelf
    rng = np.random.default_rng(seed)
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    waypoints = start + np.cumsum(rng.normal(size=(8, 7)) * 0.15, axis=0)
    waypoints[4:] += np.array([0.6, 0.9, 0.0, 0.6, 0.0, 0.4, 0.0])
    q = interpolate(waypoints, 0.003 if along else 0.01)[0]
    for query in (0.02, 0.1):
        got, calls = {}, {}
        for on in (False, True):
            world.forget()
            before = world.exact_calls
            got[on] = world.distances(q, query_distance=query, confirm_below=query, along_path=along, state_minimum=on)
            calls[on] = world.exact_calls - before
        smallest = {}
        for on in (False, True):
            c = got[on]
            d = np.full(len(q), np.inf)
            np.minimum.at(d, c.config, c.distance)
            smallest[on] = d
        np.testing.assert_array_equal(smallest[True], smallest[False])
        every = got[False]
        assert (every.distance < 0).any() and (every.distance > 0).any()
        assert calls[True] < calls[False]
        for m in np.unique(got[True].config).tolist():  # the pair of each state's smallest distance is one of its nearest
            mine = got[True].config == m
            i = np.nonzero(mine)[0][np.argmin(got[True].distance[mine])]
            same = (every.config == m) & (every.distance == got[True].distance[i])
            pairs = set(zip(every.body[same].tolist(), every.other_body[same].tolist(), every.obstacle[same].tolist()))
            assert (int(got[True].body[i]), int(got[True].other_body[i]), int(got[True].obstacle[i])) in pairs


def _inflating(world, frames, state, body, by):
    """The world's backend distance with every answer for `body` posed at `state` of `frames`,
    body first (the other order is untouched), made `by` m too large: an early GJK stop."""
    target = world.body_poses(frames)[state, body, :3, 3]
    backend_distance = world.backend.distance

    def inflated(a, b):
        d, pa, pb = backend_distance(a, b)
        if a is world._body_fcl[body] and np.allclose(a.getTranslation(), target, atol=1e-12, rtol=0):
            d += by
        return d, pa, pb

    return inflated


def test_one_overestimated_answer_does_not_vouch_for_the_states_after_it(panda_shelf, monkeypatch):
    """FCL's GJK now and then overestimates a distance by millimetres at one state (measured:
    up to 10.7 mm, about 1 in 1,000 successive answers). Skipping rests on the smaller bound of a
    pair's last two answers, so such an answer skips nothing by itself: with one answer made
    15 mm too large, the dense query reports the same rows with and without motion bounds:
    all but the inflated one, which is past the query now."""
    from scopt import collision
    from scopt.validate import interpolate

    world = panda_shelf
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = start + np.array([0.5, 0.6, 0.0, 0.5, 0.0, 0.3, 0.0])
    q = interpolate(np.stack([start, goal]), 0.002)[0]
    frames = world.robot.kinematics(q).frames
    clean = world.distances_from_frames(frames, 0.02)
    near = np.nonzero((clean.obstacle >= 0) & (clean.distance > 0.008) & (clean.distance < 0.015))[0]
    assert len(near)
    i = near[len(near) // 2]
    state, body = int(clean.config[i]), int(clean.body[i])
    monkeypatch.setattr(world.backend, "distance", _inflating(world, frames, state, body, 0.015))
    got = {}
    for on in (False, True):
        monkeypatch.setattr(collision, "_MOTION_BOUNDS", on)
        got[on] = world.distances_from_frames(frames, 0.02, path_positions=q)
    for name in ("config", "body", "obstacle", "distance"):
        np.testing.assert_array_equal(getattr(got[True], name), getattr(got[False], name))
    assert len(got[False]) == len(clean) - 1  # only the inflated answer's row is gone (26.8 mm now)


def test_a_confirmed_answer_is_measured_again_in_the_other_order(panda_shelf, monkeypatch):
    """`confirm_below`: GJK answers under it are measured again with the objects swapped and
    the smaller kept. With one near answer (under 4 mm) inflated by 15 mm in the body-first order,
    as FCL's GJK now and then stops (the UR5's base_link - upper_arm_link: 22.0 mm between
    states at 15.7 mm; the swapped call gave 15.7), the confirmed query still reports every row
    within 1e-4 m of the uninflated one; unconfirmed, that row stays 15 mm off."""
    from scopt.validate import interpolate

    world = panda_shelf
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    q = interpolate(np.stack([start, start + np.array([0.5, 0.6, 0.0, 0.5, 0.0, 0.3, 0.0])]), 0.01)[0]
    frames = world.robot.kinematics(q).frames
    clean = world.distances_from_frames(frames, 0.02, confirm_below=0.02)
    # a row whose inflated answer is still under confirm_below (the sign is what it protects)
    near = np.nonzero((clean.obstacle >= 0) & (clean.distance > 0.0) & (clean.distance < 0.004))[0]
    assert len(near)
    i = near[len(near) // 2]
    state, body = int(clean.config[i]), int(clean.body[i])
    monkeypatch.setattr(world.backend, "distance", _inflating(world, frames, state, body, 0.015))
    confirmed = world.distances_from_frames(frames, 0.02, confirm_below=0.02)
    plain = world.distances_from_frames(frames, 0.02)
    for name in ("config", "body", "obstacle"):
        np.testing.assert_array_equal(getattr(confirmed, name), getattr(clean, name))
    np.testing.assert_allclose(confirmed.distance, clean.distance, atol=1e-4, rtol=0)
    row = (plain.config == state) & (plain.body == body) & (plain.obstacle == clean.obstacle[i])
    assert plain.distance[row][0] > clean.distance[i] + 0.014  # unconfirmed, the answer stays 15 mm off
