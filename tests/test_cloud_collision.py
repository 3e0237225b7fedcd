"""The nearest-box queries of sensor obstacles (scopt.cloud_collision) against every box as an
ordinary obstacle: the same smallest distance (within NEAREST_TOLERANCE, the sign exact),
discrete and swept; gradients on an arm by finite differences; the dense check's verdict."""

import numpy as np
import pytest
from test_point_cloud import box_surface_points

import scopt
from scopt import CollisionWorld, Obstacle, PointCloud, cloud_collision
from scopt.cloud_collision import NEAREST_RELATIVE, NEAREST_TOLERANCE, nearest_reach, nearest_tolerance
from scopt.terms import distance_gradients

READY = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])


@pytest.fixture(scope="module")
def panda():
    return scopt.load_robot("panda")


def sensed_cell(seed=0):
    """A table top, a block on it and a tilted board in front of a Panda, as sampled points."""
    rng = np.random.default_rng(seed)
    table = box_surface_points((0.6, 0.8, 0.02), [0.55, 0.0, 0.1], 0.005)
    block = box_surface_points((0.08, 0.12, 0.2), [0.45, 0.1, 0.22], 0.005)
    u = np.arange(-0.15, 0.15, 0.005)
    U, V = np.meshgrid(u, u)
    board = np.column_stack([U.ravel(), V.ravel(), 0.3 * U.ravel()]) + [0.5, -0.25, 0.35]
    points = np.concatenate([table, block, board])
    return points + rng.normal(0, 0.001, points.shape)


@pytest.fixture(scope="module")
def worlds(panda):
    cloud = PointCloud(sensed_cell(), 0.01, "sensed")
    world = CollisionWorld(panda, [cloud])
    every_box = CollisionWorld(panda, [Obstacle(o.name, o.shape, o.pose) for o in world.obstacles])
    return world, every_box


def configurations(n, seed, spread=0.5):
    rng = np.random.default_rng(seed)
    return READY + rng.normal(0, spread, (n, 7))


def smallest(contacts, keys):
    """{(config, body): smallest distance} of the world rows of `contacts`."""
    out = {}
    for m, b, d, o in zip(contacts.config.tolist(), contacts.body.tolist(), contacts.distance.tolist(),
                          contacts.obstacle.tolist()):
        if o >= 0:
            out[m, b] = min(out.get((m, b), np.inf), d)
    return {k: out[k] for k in out if keys is None or k in keys}


def assert_same_keys_but_at_the_limit(got, want, query, slack=1e-6, exact_at=0.0):
    """The (waypoint, body) keys reported are the ones every box reports, but for keys whose
    distance is within the tolerance of the query distance (they may be left out)."""
    assert set(got) <= set(want)
    reach = nearest_reach(query, exact_at)
    assert all(want[key] >= reach - slack for key in set(want) - set(got))


@pytest.mark.parametrize("exact_at", [0.0, 0.01])
def test_nearest_box_is_the_smallest_distance_over_every_box(worlds, exact_at):
    world, every_box = worlds
    q = configurations(60, 1)
    query = 0.05
    nearest = world.distances(q, query_distance=query, self_collision=False, exact_at=exact_at)
    brute = every_box.distances(q, query_distance=query, self_collision=False)
    got, want = smallest(nearest, None), smallest(brute, None)
    assert len(want) > 50 and min(want.values()) < 0 < max(want.values())  # near, touching and inside
    assert_same_keys_but_at_the_limit(got, want, query, exact_at=exact_at)
    for key, d in want.items():  # never below the smallest, within the tolerance above it, the sign exact
        if key in got:
            assert d - 1e-6 <= got[key] <= d + nearest_tolerance(got[key], exact_at) + 1e-6
            assert (got[key] > 0) == (d > 0)
    # One row per waypoint, body and cloud, where every box gives one per box.
    assert len(nearest) == len(got) < len(brute) / 3


def test_nearest_box_is_tightest_at_the_distance_the_optimizer_asks(worlds):
    """`exact_at` (the SQP passes its safety margin, where its hinge acts): answers near it are
    within 0.1 mm and a tenth of their distance from it. Centred on contact, a row 1 cm away
    may be off by 0.5 mm here, which the merit of two nearby trajectories sees as noise."""
    world, every_box = worlds
    q = configurations(400, 5, spread=0.4)
    want = smallest(every_box.distances(q, query_distance=0.03, self_collision=False), None)
    got = smallest(world.distances(q, query_distance=0.03, self_collision=False, exact_at=0.01), None)
    near = [key for key in got if abs(want[key] - 0.01) < 0.003]
    assert len(near) >= 20
    assert max(got[key] - want[key] for key in near) <= NEAREST_TOLERANCE + NEAREST_RELATIVE * 0.003 + 1e-6
    assert all(want[key] - 1e-6 <= got[key] <= want[key] + nearest_tolerance(got[key], 0.01) + 1e-6 for key in got)


@pytest.mark.parametrize("limit,exact_at", [(0.05, 0.0), (0.05, 0.01), (0.012, 0.01), (0.01005, 0.01), (0.005, 0.01),
                                            (-0.01, 0.01)])
def test_nearest_reach_is_where_an_answer_can_reach_the_limit(limit, exact_at):
    """x + nearest_tolerance(x) = limit for a positive limit (the limit itself otherwise)."""
    x = nearest_reach(limit, exact_at)
    if limit > 0:
        assert x + nearest_tolerance(x, exact_at) == pytest.approx(limit, abs=1e-12)
        assert x < limit
    else:
        assert x == limit


@pytest.mark.parametrize("exact_at", [0.0, 0.01])
def test_swept_nearest_box_is_the_smallest_swept_distance_over_every_box(worlds, exact_at):
    world, every_box = worlds
    q = configurations(30, 2, spread=0.4)
    q = np.repeat(q, 2, axis=0)
    q[1::2] += np.random.default_rng(3).normal(0, 0.08, (30, 7))  # 30 short segments (and 29 long ones)
    query = 0.03
    got = smallest(world.swept_distances(q, query, exact_at=exact_at), None)
    want = smallest(every_box.swept_distances(q, query), None)
    assert len(want) > 20
    assert_same_keys_but_at_the_limit(got, want, query, slack=2e-5, exact_at=exact_at)
    for key, d in want.items():  # GJK's tolerance on the hulls: 2e-5 m
        if key in got:
            assert d - 2e-5 <= got[key] <= d + nearest_tolerance(got[key], exact_at) + 2e-5


def test_nearest_distance_gradient_on_an_arm_matches_finite_differences(worlds, panda, monkeypatch):
    # The distance to the cloud (the smallest over its boxes, asked exactly: no relative
    # tolerance) has the reported row's n^T J as its gradient.
    monkeypatch.setattr(cloud_collision, "NEAREST_RELATIVE", 0.0)
    world, _ = worlds
    checked = 0
    for q in configurations(40, 4, spread=0.4):
        c = world.distances(q, query_distance=0.05, self_collision=False)
        if not len(c):
            continue
        i = int(np.argmin(c.distance))
        b = int(c.body[i])
        link_of = np.array([body.link_index for body in panda.collision_bodies])
        grad = distance_gradients(panda.kinematics(q[None]), np.zeros(1, int), c.select([i]), link_of)[0]

        def d_of(qq, b=b):
            cc = world.distances(qq, query_distance=0.2, self_collision=False)
            return cc.distance[cc.body == b].min()

        eps = 1e-6
        fd = np.array([(d_of(q + e) - d_of(q - e)) / (2 * eps) for e in np.eye(7) * eps])
        if np.linalg.norm(fd - grad) > 1e-3 * max(1.0, np.linalg.norm(fd)):
            # a change of nearest box (or feature) within eps: rare; the next configuration decides
            continue
        checked += 1
    assert checked >= 8


def test_swept_nearest_gradient_on_an_arm_matches_finite_differences(worlds, panda, monkeypatch):
    monkeypatch.setattr(cloud_collision, "NEAREST_RELATIVE", 0.0)
    world, _ = worlds
    rng = np.random.default_rng(6)
    link_of = np.array([body.link_index for body in panda.collision_bodies])
    checked = tried = 0
    for q0 in configurations(40, 7, spread=0.4):
        Q = np.stack([q0, q0 + rng.normal(0, 0.05, 7)])
        s = world.swept_distances(Q, 0.05)
        if not len(s):
            continue
        tried += 1
        i = int(np.argmin(s.distance))
        b = int(s.body[i])
        kin = panda.kinematics(Q)
        J0 = kin.point_jacobians(np.array([0]), link_of[[b]], s.point[[i]])[0]
        J1 = kin.point_jacobians(np.array([1]), link_of[[b]], s.point_next[[i]])[0]
        grad = np.concatenate([s.alpha[i] * s.normal[i] @ J0, (1 - s.alpha[i]) * s.normal[i] @ J1])
        direction = rng.normal(size=14)
        direction /= np.linalg.norm(direction)

        def d_of(QQ, b=b):
            ss = world.swept_distances(QQ, 0.2)
            return ss.distance[ss.body == b].min()

        eps = 1e-6
        fd = (d_of(Q + eps * direction.reshape(2, 7)) - d_of(Q - eps * direction.reshape(2, 7))) / (2 * eps)
        if abs(fd - grad @ direction) < 2e-3:
            checked += 1
    assert tried >= 10 and checked >= 0.7 * tried


def test_dense_check_against_a_cloud_agrees_with_every_box(worlds, panda):
    # The dense check is the certificate behind `success`: through the nearest-box queries it
    # finds every collision that checking each box does, and the same clearance.
    world, every_box = worlds
    rng = np.random.default_rng(8)
    verdicts = set()
    for _ in range(6):
        a, b = READY + rng.normal(0, 0.4, 7), READY + rng.normal(0, 0.4, 7)
        path = np.linspace(a, b, 12)
        p_cloud = scopt.Problem(panda, world, a, b)
        p_boxes = scopt.Problem(panda, every_box, a, b)
        r_cloud, r_boxes = scopt.validate(p_cloud, path), scopt.validate(p_boxes, path)
        assert r_cloud.collision_free == r_boxes.collision_free
        slack = NEAREST_TOLERANCE + NEAREST_RELATIVE * np.abs(r_boxes.clearance) + 1e-6
        assert np.all(r_cloud.clearance >= r_boxes.clearance - 1e-6) and np.all(r_cloud.clearance <= r_boxes.clearance + slack)
        assert (r_cloud.clearance > 0).tolist() == (r_boxes.clearance > 0).tolist()
        verdicts.add(r_cloud.collision_free)
    assert verdicts == {True, False}


@pytest.mark.parametrize("exact_at", [0.0, 0.01])
def test_state_minimum_is_each_states_smallest_distance_over_every_box(worlds, exact_at):
    # The dense check asks for each state's smallest distance only (state_minimum): one cloud row
    # per state, its distance within the tolerance of the smallest over every body and box, the
    # sign exact, and no state within reach of the query left out.
    world, every_box = worlds
    q = configurations(40, seed=11, spread=0.45)
    query = 0.05
    got = world.distances(q, query_distance=query, exact_at=exact_at, confirm_below=query, state_minimum=True)
    want = every_box.distances(q, query_distance=query, confirm_below=query)
    cloud_rows = got.obstacle >= 0
    assert len(np.unique(got.config[cloud_rows])) == cloud_rows.sum()  # one row per state
    truth = np.full(len(q), np.inf)
    np.minimum.at(truth, want.config[want.obstacle >= 0], want.distance[want.obstacle >= 0])
    answer = np.full(len(q), np.inf)
    np.minimum.at(answer, got.config[cloud_rows], got.distance[cloud_rows])
    reported = np.isfinite(answer)
    assert reported.sum() >= 10 and (~reported).sum() >= 1  # the sample has both
    assert np.all(truth[~reported] >= nearest_reach(query, exact_at) - 1e-6)
    d, t = answer[reported], truth[reported]
    assert np.all(d >= t - 1e-6) and np.all(d <= t + nearest_tolerance(t, exact_at) + 1e-6)
    assert np.array_equal(d > 0, t > 0)
    assert (t <= 0).any() and (t > 0).any()
    # and the rows of the per-body query agree with it
    per_body = world.distances(q, query_distance=query, exact_at=exact_at, confirm_below=query)
    rows = per_body.obstacle >= 0
    body_min = np.full(len(q), np.inf)
    np.minimum.at(body_min, per_body.config[rows], per_body.distance[rows])
    assert np.array_equal(np.isfinite(body_min), reported)


def test_static_link_reports_its_nearest_box_once(panda):
    # The base (no planning joint moves it) stands 1 cm above a sensed floor: one static row
    # per link and cloud, the floor's nearest box, not one per box.
    floor = box_surface_points((0.8, 0.8, 0.01), [0.0, 0.0, -0.015], 0.005)
    world = CollisionWorld(panda, [PointCloud(floor, 0.01, "floor")])
    static = world.static_distances()
    base = [(name, d) for name, d in static if name.startswith("panda_link0 - floor/")]
    assert len(base) == 1
    every_box = CollisionWorld(panda, [Obstacle(o.name, o.shape, o.pose) for o in world.obstacles])
    want = min(d for name, d in every_box.static_distances() if name.startswith("panda_link0 - "))
    assert want - 1e-6 <= base[0][1] <= want + NEAREST_TOLERANCE + NEAREST_RELATIVE * want + 1e-6


def test_dense_check_against_a_cloud_is_conservative_against_its_cells(panda):
    # The certificate treats every occupied cell as a solid cube (fit "cells", the default):
    # checked against each cell as a cube of its own, the verdicts are the same along every
    # path, and the clearance is the same wherever the robot is clear of them (the merged
    # boxes are exactly the cells' union).
    points = sensed_cell(9)
    r = 0.02  # coarse, to keep the cube-by-cube world small
    world = CollisionWorld(panda, [PointCloud(points, r, "sensed")])
    cells = np.unique(np.floor(points / r).astype(int), axis=0)
    cubes = CollisionWorld(panda, [Obstacle.at(f"cell{i}", scopt.Box((r, r, r)), (c + 0.5) * r) for i, c in enumerate(cells)])
    volume = sum(np.prod(o.shape.size) for o in world.obstacles)
    assert volume == pytest.approx(len(cells) * r ** 3)  # the boxes are the cells, nothing more or less
    rng = np.random.default_rng(10)
    verdicts = set()
    for _ in range(6):
        a, b = READY + rng.normal(0, 0.4, 7), READY + rng.normal(0, 0.4, 7)
        path = np.linspace(a, b, 12)
        r_cloud = scopt.validate(scopt.Problem(panda, world, a, b), path)
        r_cubes = scopt.validate(scopt.Problem(panda, cubes, a, b), path)
        assert r_cloud.collision_free == r_cubes.collision_free
        assert (r_cloud.clearance > 0).tolist() == (r_cubes.clearance > 0).tolist()
        clear = r_cubes.clearance > 0
        slack = NEAREST_TOLERANCE + NEAREST_RELATIVE * r_cubes.clearance[clear] + 1e-6
        assert np.all(np.abs(r_cloud.clearance[clear] - r_cubes.clearance[clear]) <= slack)
        verdicts.add(r_cloud.collision_free)
    assert verdicts == {True, False}


def posed_polytopes(world, panda, q):
    """The cloud queries, the cloud's group, the body poses at configurations q (M, 7), and
    every (waypoint m, polytope body b) pair checked against the cloud."""
    queries = world._cloud
    grp = queries.groups[0]
    poses = world.body_poses(panda.kinematics(q).frames)
    bodies = np.array([b for b in grp.bodies if not queries.sphere[b]])
    return queries, grp, poses, np.repeat(np.arange(len(q)), len(bodies)), np.tile(bodies, len(q))


def test_dop_of_the_asked_pairs_bounds_each_body_exactly(worlds, panda):
    """Each asked (waypoint, body)'s 26-DOP is its hull's exact extent along the 13 axes
    (attained by the body points it reports, which lie on the body's hull), the pairs asked
    one query apart agreeing with those asked together."""
    world, _ = worlds
    queries, grp, poses, m, b = posed_polytopes(world, panda, configurations(5, 7))
    half = len(m) // 2  # asked in two parts, then all at once: the second call reuses the first's
    def asked(m, b):
        low, high, at = queries._dop(grp, poses, m, b)
        return low, high, at.all(True), at.all(False)

    first, second = asked(m[:half], b[:half]), asked(m[half:], b[half:])
    low, high, at_low, at_high = (np.concatenate([u, v]) for u, v in zip(first, second))
    for mine, whole in zip((low, high, at_low, at_high), asked(m, b)):
        np.testing.assert_array_equal(mine, whole)
    axes = cloud_collision._AXES
    for i, (mi, bi) in enumerate(zip(m.tolist(), b.tolist())):
        T = poses[mi, bi]
        local = (world._hull_models[bi] @ T[:3, :3].T + T[:3, 3]) @ grp.R  # hull vertices, cloud frame
        along = local @ axes.T
        np.testing.assert_allclose(low[i], along.min(axis=0), atol=1e-12)
        np.testing.assert_allclose(high[i], along.max(axis=0), atol=1e-12)
        np.testing.assert_allclose(np.einsum("ji,ji->j", at_low[i], axes), low[i], atol=1e-12)
        np.testing.assert_allclose(np.einsum("ji,ji->j", at_high[i], axes), high[i], atol=1e-12)


def test_box_gap_prefilter_never_exceeds_the_dop_bound_nor_the_true_distance(worlds, panda):
    """The bounding-box gap that screens candidates before the DOP test is a lower bound on
    the body-box distance (FCL's) and never above the DOP's own lower bound, so screening by
    it removes no candidate the DOP test would keep."""
    import fcl

    world, _ = worlds
    queries, grp, poses, m, b = posed_polytopes(world, panda, configurations(4, 11))
    low, high, at = queries._dop(grp, poses, m, b)
    rng = np.random.default_rng(4)
    u = np.repeat(np.arange(len(m)), 6)
    k = rng.integers(0, len(grp.index), len(u))
    gap = queries._box_gap(low, high, grp, k, u)
    lower, upper = queries._separation(low, high, at, grp, k, u)
    assert np.all(gap <= lower) and np.all(lower <= upper)
    request, checked = fcl.DistanceRequest(enable_signed_distance=True), 0
    for i in range(0, len(u), 7):
        body, obstacle = int(b[u[i]]), int(grp.index[k[i]])
        T = poses[m[u[i]], body]
        obj = world._body_fcl[body]
        obj.setRotation(T[:3, :3])
        obj.setTranslation(T[:3, 3])
        d = fcl.distance(obj, world._obs_fcl[obstacle], request, fcl.DistanceResult())
        if d > 0:
            assert gap[i] <= d + 1e-9
            checked += 1
    assert checked > 10 and np.any(gap > 0.05)  # some candidates are screened out


def test_candidates_are_every_box_within_reach_in_query_cluster_box_order(worlds):
    """The two-level prefilter (clusters, then their subclusters) keeps exactly the boxes whose
    gap to a ball is below its radius plus the limit, with that gap less the radius, ordered
    by query, then cluster, then box (the order the branch and bound meets ties in)."""
    world, _ = worlds
    grp = world._cloud.groups[0]
    rng = np.random.default_rng(5)
    centres = rng.uniform(grp.all_lo - 0.2, grp.all_hi + 0.2, (300, 3))
    radius = rng.uniform(0.02, 0.15, 300)
    limit = 0.04
    q, k, gap = grp.candidates(centres, radius, limit)
    outside = np.maximum(grp.lo[None] - centres[:, None], 0.0) + np.maximum(centres[:, None] - grp.hi[None], 0.0)
    every = np.sqrt((outside ** 2).sum(axis=2)) - radius[:, None]  # (queries, boxes)
    want_q, want_k = np.nonzero(every < limit)
    order = np.lexsort((want_k, grp.cluster_of[want_k], want_q))
    assert len(want_q) > 1000 and len(want_q) < 0.5 * every.size  # a real screen
    np.testing.assert_array_equal(q, want_q[order])
    np.testing.assert_array_equal(k, want_k[order])
    np.testing.assert_allclose(gap, every[want_q[order], want_k[order]], atol=1e-12)


def test_clearance_grid_never_exceeds_the_distance_to_the_nearest_box(worlds):
    world, _ = worlds
    grp = world._cloud.groups[0]
    rng = np.random.default_rng(7)
    points = rng.uniform(grp.all_lo - 0.1, grp.all_hi + 0.1, (4000, 3))  # the cloud's frame
    gap = np.maximum(grp.lo[None] - points[:, None], 0.0) + np.maximum(points[:, None] - grp.hi[None], 0.0)
    true = np.sqrt((gap ** 2).sum(axis=2)).min(axis=1)  # 0 inside a box
    bound = grp.clearance(points)
    assert np.all(bound <= true + 1e-9)
    inside = np.isfinite(bound)
    assert inside.sum() > 1000 and np.mean(bound[inside] > true[inside] - 0.05) > 0.8  # and not useless


def test_witness_plane_bounds_never_exceed_a_box_distance(worlds, panda):
    # The plane through a separated answer's body witness, normal to the witness pair, has
    # the convex body on its far side: a box's gap below it is a lower bound on its distance.
    import fcl

    world, every_box = worlds
    grp = world._cloud.groups[0]
    plane = world._cloud._plane_bounds(grp, np.arange(len(grp.index)))
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    checked = useful = 0
    for q in configurations(20, 8, spread=0.4):
        poses = world.body_poses(panda.kinematics(q[None]).frames)[0]
        for b in grp.bodies.tolist():
            body = every_box._body_fcl[b]
            body.setRotation(poses[b, :3, :3])
            body.setTranslation(poses[b, :3, 3])
            d = np.array([fcl.distance(body, every_box._obs_fcl[o], request, fcl.DistanceResult())
                          for o in grp.index.tolist()])
            k = int(np.argmin(d))
            if d[k] <= 0.002 or d[k] > 0.1:
                continue
            result = fcl.DistanceResult()
            fcl.distance(body, every_box._obs_fcl[grp.index[k]], request, result)
            lower = plane(np.arange(len(d)), np.array(result.nearest_points[0]), np.array(result.nearest_points[1]))
            assert np.all(lower <= d + 1e-6)
            checked += 1
            useful += int(np.mean(lower > d[k] - 0.002) > 0.5)  # most of the cloud lies behind the plane
    assert checked >= 10 and useful >= checked // 2


def test_dop_of_a_sphere_body_is_its_centre_plus_minus_its_radius(tmp_path):
    from test_point_cloud import gantry

    robot = gantry(tmp_path, '<sphere radius="0.05"/>')
    cloud = PointCloud(box_surface_points((0.2, 0.2, 0.2), np.zeros(3), 0.01), 0.02, "sensed")
    world = CollisionWorld(robot, [cloud])
    queries, grp = world._cloud, world._cloud.groups[0]
    q = np.random.default_rng(5).uniform(-0.3, 0.3, (4, robot.dof))
    frames = robot.kinematics(q).frames
    poses = world.body_poses(frames)
    b = int(np.nonzero(queries.sphere)[0][0])
    low, high, at = queries._dop(grp, poses, np.arange(4), np.full(4, b))
    body = robot.collision_bodies[b]
    centre = (np.einsum("mij,j->mi", poses[:, b, :3, :3], body.sphere_center) + poses[:, b, :3, 3]) @ grp.R
    along = centre @ cloud_collision._AXES.T
    np.testing.assert_allclose(low, along - 0.05, atol=1e-12)
    np.testing.assert_allclose(high, along + 0.05, atol=1e-12)
    np.testing.assert_allclose(at.all(True), centre[:, None] - 0.05 * cloud_collision._AXES, atol=1e-12)
    np.testing.assert_allclose(at.all(False), centre[:, None] + 0.05 * cloud_collision._AXES, atol=1e-12)
