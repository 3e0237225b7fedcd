"""Terms: values and linearizations against finite differences; the lesson's properties."""

import numpy as np
import pytest
import scipy.sparse as sp

import scopt
from scopt import Box, CollisionWorld, Obstacle, PointCloud
from scopt.terms import (CollisionPenalty, SmoothnessCost, VelocityLimits, difference_matrix,
                         reduced_smoothness, smoothness_hessian_full)


def bandwidth(M) -> int:
    M = sp.coo_matrix(M)
    return int(np.max(np.abs(M.row - M.col))) if M.nnz else 0


def test_velocity_hessian_is_tridiagonal_and_acceleration_pentadiagonal():
    Hv = smoothness_hessian_full(12, {1: 1.0})
    Ha = smoothness_hessian_full(12, {2: 1.0})
    Hj = smoothness_hessian_full(12, {3: 1.0})
    assert bandwidth(Hv) == 1 and bandwidth(Ha) == 2 and bandwidth(Hj) == 3
    # every band is really filled (the diagonals next to the main one are non-zero)
    assert np.all(Ha.diagonal(2) != 0) and np.all(Hv.diagonal(1) != 0)


@pytest.mark.parametrize("weights", [{1: 1.0}, {2: 1.0}, {2: 1.0, 3: 0.1}, {1: 0.5, 2: 1.0, 3: 0.1}])
@pytest.mark.parametrize("M", [4, 9, 41])
def test_reduced_smoothness_hessian_is_positive_definite(weights, M):
    H_int, _ = reduced_smoothness(M, weights)
    eig = np.linalg.eigvalsh(H_int.toarray())
    assert eig.min() > 1e-10
    full = smoothness_hessian_full(M, weights).toarray()
    assert np.linalg.eigvalsh(full).min() > -1e-9  # the full Hessian is only semidefinite
    assert np.linalg.matrix_rank(full) < M


def test_jerk_alone_is_not_enough_with_fixed_endpoints():
    # q_k = c k (k - N) has zero third differences and keeps both endpoints: a null direction.
    H_int, _ = reduced_smoothness(9, {3: 1.0})
    k = np.arange(1, 8.0)
    assert np.allclose(H_int @ (k * (k - 8)), 0)
    with pytest.raises(ValueError, match="jerk"):
        SmoothnessCost(9, 2, np.zeros(2), np.ones(2), velocity=0.0, acceleration=0.0, jerk=1.0)


def test_difference_matrix_on_polynomials():
    k = np.arange(10.0)
    assert np.allclose(difference_matrix(10, 1) @ (3 * k + 1), 3)
    assert np.allclose(difference_matrix(10, 2) @ (k**2), 2)
    assert np.allclose(difference_matrix(10, 3) @ (k**3), 6)


def test_smoothness_cost_matches_direct_sum_and_gradient():
    rng = np.random.default_rng(0)
    M, n = 15, 3
    start, goal = rng.normal(size=n), rng.normal(size=n)
    cost = SmoothnessCost(M, n, start, goal, velocity=0.3, acceleration=1.0, jerk=0.2)
    traj = np.vstack([start, rng.normal(size=(M - 2, n)), goal])
    x = traj[1:-1].ravel()
    quad = cost.quadratic()
    direct = sum(0.5 * w * np.sum(np.diff(traj, n=o, axis=0) ** 2) for o, w in [(1, 0.3), (2, 1.0), (3, 0.2)])
    assert 0.5 * x @ (quad.H @ x) + quad.g @ x + quad.c == pytest.approx(direct, rel=1e-12)
    assert cost.value(traj) == pytest.approx(direct, rel=1e-12)
    eps = 1e-6
    fd = np.zeros_like(x)
    for i in range(len(x)):
        d = np.zeros_like(x)
        d[i] = eps
        tp, tm = traj.copy(), traj.copy()
        tp[1:-1] += d.reshape(M - 2, n)
        tm[1:-1] -= d.reshape(M - 2, n)
        fd[i] = (cost.value(tp) - cost.value(tm)) / (2 * eps)
    assert np.allclose(cost.gradient(traj), fd, atol=1e-7)


def test_straight_line_minimizes_acceleration_cost():
    start, goal = np.array([0.0, 1.0]), np.array([2.0, -1.0])
    cost = SmoothnessCost(11, 2, start, goal)
    quad = cost.quadratic()
    x = sp.linalg.spsolve(quad.H.tocsc(), -quad.g)
    line = np.linspace(start, goal, 11)[1:-1].ravel()
    assert np.allclose(x, line, atol=1e-10)


def test_velocity_limit_rows():
    start, goal = np.zeros(2), np.array([1.0, 0.2])
    vl = VelocityLimits(6, 2, start, goal, max_step=[0.25, 0.1])
    G, h = vl.rows()
    line = np.linspace(start, goal, 6)
    assert np.all(G @ line[1:-1].ravel() <= h + 1e-12)  # steps of 0.2 and 0.04 are allowed
    bad = line.copy()
    bad[1, 0] = 0.3  # a first step of 0.3 > 0.25
    assert np.any(G @ bad[1:-1].ravel() > h)


# ----------------------------------------------------------------- collision linearization


@pytest.fixture(scope="module")
def panda_world():
    panda = scopt.load_robot("panda")
    obstacles = [Obstacle.at("shelf", Box((0.6, 1.0, 0.03)), position=(0.5, 0.0, 0.45)),
                 Obstacle.at("post", Box((0.05, 0.05, 1.0)), position=(0.35, 0.25, 0.5))]
    return CollisionWorld(panda, obstacles)


def _rows(term, traj, near=np.inf):
    out = {}
    for kind, c, h in term.contacts(traj):
        for i in range(len(c)):
            if c.distance[i] > near:
                continue
            key = (kind, int(c.config[i]), int(c.body[i]), int(c.obstacle[i]), int(c.other_body[i]))
            out[key] = h[i]
    return out


def test_collision_linearization_matches_finite_differences(panda_world):
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = np.array([0.9, 0.3, 0.2, -1.6, 0.1, 2.0, 0.5])
    M = 8
    term = CollisionPenalty(panda_world, start, goal, M, margin=0.05, buffer=0.1, swept=True, self_collision=True)
    traj = np.linspace(start, goal, M)
    lin = term.linearize(traj)
    x0 = traj[1:-1].ravel()
    h0 = lin.A @ x0 + lin.b
    every = _rows(term, traj)
    # The zero-order term is the residual d_required - sd; check it against distances queried
    # independently of the term (discrete pairs at the internal waypoints).
    independent = panda_world.distances(traj[1:-1], query_distance=0.05 + 0.1)
    for i, key in enumerate(every):
        kind, k, body, obstacle, other = key
        if kind != "discrete":
            continue
        match = np.nonzero((independent.config == k - 1) & (independent.body == body)
                           & (independent.obstacle == obstacle) & (independent.other_body == other))[0]
        assert len(match) == 1, key
        required = term.requirement.required(independent.select(match), np.array([float(k)]))[0]
        assert h0[i] == pytest.approx(required - independent.distance[match[0]], abs=1e-9), key
    # GJK's answer for far pairs carries errors of ~1e-5 m; near pairs (the ones that matter) are exact.
    keep = [i for i, k in enumerate(every) if k in _rows(term, traj, near=0.06)]
    keys = [list(every)[i] for i in keep]
    base = {k: every[k] for k in keys}
    h0 = h0[keep]
    assert len(base) > 5
    rng = np.random.default_rng(4)
    kinds_checked = set()
    for trial in range(3):
        dx = rng.normal(size=x0.shape) * 1e-4
        pert = traj.copy()
        pert[1:-1] += dx.reshape(M - 2, -1)
        new = _rows(term, pert)
        predicted = (lin.A @ (x0 + dx) + lin.b)[keep]
        for i, k in enumerate(keys):
            if k in new:
                # first order: the error is O(|dx|^2) plus FCL's ~1e-8 m noise
                assert new[k] - base[k] == pytest.approx(predicted[i] - h0[i], abs=2e-6), k
                kinds_checked.add(k[0])
    assert {"discrete", "swept"} <= kinds_checked


def test_self_pairs_enter_within_the_near_buffer(panda_world):
    # World pairs enter the penalty within margin + buffer, self pairs (at the waypoints and
    # the midpoints) only within margin + buffer / 4: exactly the self pairs an independent
    # query finds that near, no others, while farther ones exist in the full query.
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = np.array([0.9, 0.3, 0.2, -1.6, 0.1, 2.0, 0.5])
    M = 8
    margin, buffer = 0.015, 0.04
    term = CollisionPenalty(panda_world, start, goal, M, margin=margin, buffer=buffer, swept=True, self_collision=True)
    traj = np.linspace(start, goal, M)
    near = margin + buffer / 4
    mids = 0.5 * (traj[:-1] + traj[1:])
    expected = {}
    for kind, configs, offset in (("discrete", traj[1:-1], 1), ("midpoint", mids, 0)):
        found = panda_world.distances(configs, query_distance=margin + buffer, world=False)
        assert np.any(found.distance >= near)  # some self pairs lie between the two buffers
        for i in np.nonzero(found.distance < near)[0]:
            expected[(kind, int(found.config[i]) + offset, int(found.body[i]), int(found.other_body[i]))] = \
                found.distance[i]
    got = {}
    for kind, c, _ in term.contacts(traj):
        for i in np.nonzero(c.other_body >= 0)[0]:
            got[(kind, int(c.config[i]), int(c.body[i]), int(c.other_body[i]))] = c.distance[i]
    assert expected and set(got) == set(expected)
    assert all(got[k] == pytest.approx(expected[k], abs=1e-9) for k in got)
    world_rows = [c.distance[c.obstacle >= 0] for kind, c, _ in term.contacts(traj) if kind == "discrete"]
    assert np.concatenate(world_rows).max() > near  # world pairs keep the whole buffer


@pytest.mark.parametrize("free_goal", [False, True])
def test_discrete_query_with_the_fixed_endpoints_computed_once_is_the_single_query(panda_world, free_goal):
    # CollisionPenalty keeps the fixed endpoints' discrete rows from its first query: every
    # later query gives the rows, values and order of one query over all waypoints.
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = np.array([0.5, 0.3, 0.2, -1.6, 0.1, 2.0, 0.5])  # the hand near the shelf at the goal
    M = 8
    term = CollisionPenalty(panda_world, start, None if free_goal else goal, M, margin=0.015, buffer=0.04,
                            swept=True, self_collision=True, free_goal=free_goal)
    rng = np.random.default_rng(5)
    for trial in range(3):
        traj = np.linspace(start, goal, M) + np.vstack([np.zeros(7), rng.normal(size=(M - 2, 7)) * 0.2 * trial,
                                                        np.zeros(7)])
        if free_goal:
            traj[-1] += rng.normal(size=7) * 0.1 * trial
        frames = panda_world.robot.kinematics(traj).frames
        mid_frames = panda_world.robot.kinematics(0.5 * (traj[1:] + traj[:-1])).frames
        want = panda_world.distances_from_frames(frames, 0.055, True, True, 0.025)
        want_mids = panda_world.distances_from_frames(mid_frames, 0.025, world=False, self_collision=True)
        got, none = term._discrete(frames, 0.055, 0.025)
        # with the midpoints' self pairs: those of the waypoints and the midpoints in one query
        got_too, mids = term._discrete(frames, 0.055, 0.025, mid_frames)
        assert none is None and np.any(want.config == 0) and np.any(want.config == M - 1)
        assert len(want_mids) and len(want.select(want.obstacle < 0))
        for name in ("config", "body", "other_body", "obstacle", "distance", "point", "other_point", "normal"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
            np.testing.assert_array_equal(getattr(got_too, name), getattr(want, name))
            np.testing.assert_array_equal(getattr(mids, name), getattr(want_mids, name))


def test_endpoint_relaxation_never_asks_a_segment_for_more_than_its_nearer_end():
    """A goal 3 mm from a wall (margin 10 mm): the requirement ramps up from half that clearance,
    and a swept segment asks what its nearer waypoint asks. Its hull holds both poses, so the
    segment next to the goal can be no farther from the wall than the goal itself: asking more
    (as the ramp at k + 0.5 did) is a row no step can satisfy."""
    from scopt.terms import EndpointClearance

    robot = scopt.load_robot("point2d")
    world = CollisionWorld(robot, [Obstacle.at("wall", Box((0.2, 0.2, 0.2)), position=(1.0, 0.0, 0.0))])
    face = float(world.distances(np.zeros(2)).distance.min())  # the wall's face less the body's radius, m
    goal = np.array([face - 0.003, 0.0])  # 3 mm from the wall
    contacts = world.distances(goal, query_distance=0.05)
    assert contacts.distance.min() == pytest.approx(0.003, abs=1e-6)
    margin, waypoints = 0.01, 12
    need = EndpointClearance(world, np.array([0.0, 0.3]), goal, waypoints, margin, ramp=3)
    segments = waypoints - 1
    one = contacts.select(np.array([int(np.argmin(contacts.distance))]))

    def required(position):
        return float(need.required(one, np.array([position]))[0])

    assert required(segments) == pytest.approx(0.0015)  # the goal itself: half its clearance
    assert required(segments - 1) == pytest.approx(0.0015 + margin / 3)  # one waypoint back
    assert required(segments - 0.5) <= 0.003  # the last segment: no more than the goal's clearance
    for k in range(segments):  # every segment: at most what either of its waypoints asks
        assert required(k + 0.5) <= min(required(k), required(k + 1)) + 1e-15
    assert required(segments - 4) == pytest.approx(margin)  # beyond the ramp: the margin


def test_a_relaxed_segment_asks_its_bulge_up_to_most_of_the_endpoints_clearance():
    """Next to a goal 3 mm from a wall the last segment asks half that (1.5 mm) of its hull;
    with the segment's bulge (how far the curved sweep strays from the hull) it asks the bulge
    instead when larger, but never more than 0.9 of the goal's clearance (which bounds the
    hull's), nor more than the ramp's value further back."""
    from scopt.terms import EndpointClearance

    robot = scopt.load_robot("point2d")
    world = CollisionWorld(robot, [Obstacle.at("wall", Box((0.2, 0.2, 0.2)), position=(1.0, 0.0, 0.0))])
    face = float(world.distances(np.zeros(2)).distance.min())
    goal = np.array([face - 0.003, 0.0])
    contacts = world.distances(goal, query_distance=0.05)
    one = contacts.select(np.array([int(np.argmin(contacts.distance))]))
    margin, waypoints = 0.01, 12
    need = EndpointClearance(world, np.array([0.0, 0.3]), goal, waypoints, margin, ramp=3)
    last = np.array([waypoints - 1.5])

    def asked(bulge, position=last):
        return float(need.required(one, position, np.array([bulge]))[0])

    assert asked(0.0) == pytest.approx(0.0015)  # no bulge: as before
    assert asked(0.002) == pytest.approx(0.002)  # the bulge, above half the clearance
    assert asked(0.05) == pytest.approx(0.9 * 0.003)  # capped below the goal's own clearance
    assert asked(0.05, np.array([2.5])) == pytest.approx(margin)  # far from the goal: the margin


def test_the_bulge_is_how_far_the_sweep_strays_from_its_two_poses(panda_world):
    """`CollisionPenalty._bulge_geometry` against the densely sampled sweep: the largest distance of a
    hull vertex, along the joint-space segment, from the chord between its two end positions."""
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = np.array([0.9, 0.3, 0.2, -1.6, 0.1, 2.0, 0.5])
    M = 8
    term = CollisionPenalty(panda_world, start, goal, M, margin=0.05, buffer=0.1, swept=True, self_collision=True)
    traj = np.linspace(start, goal, M)
    kin, parts = term._query(traj)
    swept = dict(parts)["swept"]
    rows = np.arange(len(swept))
    bulge = term._bulge_geometry(kin, swept.config[rows], swept.body[rows], M)[0]
    assert len(rows) > 5 and np.all(bulge > 0)
    robot = panda_world.robot
    t = np.linspace(0.0, 1.0, 41)
    for i in rows.tolist():
        s, b = int(swept.config[i]), int(swept.body[i])
        q = traj[s] + t[:, None] * (traj[s + 1] - traj[s])
        poses = panda_world.body_poses(robot.kinematics(q).frames)[:, b]
        V = panda_world._hull_models[b]
        x = np.einsum("tij,vj->tvi", poses[:, :3, :3], V) + poses[:, None, :3, 3]  # (t, V, 3)
        chord = x[0][None] + t[:, None, None] * (x[-1] - x[0])[None]
        strays = np.linalg.norm(x - chord, axis=2).max()
        assert strays * 0.95 <= bulge[i] <= strays * 1.0 + 1e-12, (i, strays, bulge[i])


def test_bulge_rows_gradient_matches_finite_differences(panda_world):
    """A bulge row's gradient (`CollisionPenalty.bulge_gradients`, on both waypoints of its
    segment) against central differences of the bulge itself, along random directions."""
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = np.array([0.9, 0.3, 0.2, -1.6, 0.1, 2.0, 0.5])
    M = 8
    term = CollisionPenalty(panda_world, start, goal, M, margin=0.05, buffer=0.1, swept=True, self_collision=True)
    traj = np.linspace(start, goal, M)
    traj[1:-1] += np.random.default_rng(5).normal(size=(M - 2, 7)) * 0.05  # curved: larger bulges
    kin, parts = term._query(traj)
    swept = dict(parts)["swept"]
    geo = term._bulge_geometry(kin, swept.config, swept.body, M)
    rows, h = term._bulge_rows(swept, geo, np.full(len(swept), 0.001))
    assert len(rows) > 5 and np.allclose(h, rows.distance - 0.001)
    keys = list(zip(rows.config.tolist(), rows.body.tolist()))
    assert len(set(keys)) == len(keys)  # one row per segment and body
    g0, g1 = term.bulge_gradients(kin, rows, M)
    rng = np.random.default_rng(6)
    eps = 1e-6
    for _ in range(3):
        d = rng.normal(size=traj.shape)
        d[[0, -1]] = 0.0
        values = []
        for sign in (1.0, -1.0):
            q = traj + sign * eps * d
            values.append(term._bulge_geometry(term.robot.kinematics(np.vstack([q, 0.5 * (q[:-1] + q[1:])])),
                                               rows.config, rows.body, M)[0])
        fd = (values[0] - values[1]) / (2 * eps)
        predicted = np.einsum("rn,rn->r", g0, d[rows.config]) + np.einsum("rn,rn->r", g1, d[rows.config + 1])
        np.testing.assert_allclose(predicted, fd, rtol=1e-4, atol=1e-7)


def test_a_bulging_segment_next_to_a_tight_goal_gets_a_bulge_row():
    """A goal 3 mm from a wall: the last segment's swept rows are relaxed and ask at most 0.9
    of the goal's clearance of their hull; the segment also gets one bulge row per body,
    bulge - that cap (the 2R arm's links sweep arcs: a bulge), linearized with the bulge's
    own gradient on the last free waypoint."""
    robot = scopt.load_robot("planar2r")
    goal = np.array([1.2, 0.25])
    tip = robot.kinematics(goal[None]).frames[0, -1, :3, 3]
    wall = tip + np.array([0.0, 0.3, 0.0])  # a wall beyond the tip, then moved to 3 mm from the arm
    probe = CollisionWorld(robot, [Obstacle.at("wall", Box((0.4, 0.1, 0.4)), position=wall)])
    first = probe.distances(goal, query_distance=1.0)
    i = int(np.argmin(first.distance))
    wall = wall + first.normal[i] * (first.distance[i] - 0.003)
    world = CollisionWorld(robot, [Obstacle.at("wall", Box((0.4, 0.1, 0.4)), position=wall)])
    clearance = float(world.distances(goal, query_distance=0.5).distance.min())
    assert 0.002 < clearance < 0.004, clearance
    start = np.array([-0.6, 0.9])
    M = 6
    term = CollisionPenalty(world, start, goal, M, margin=0.01, buffer=0.04, swept=True, self_collision=False)
    traj = np.linspace(start, goal, M)
    found = {kind: (c, h) for kind, c, h in term.contacts(traj)}
    assert "bulge" in found, list(found)
    rows, h = found["bulge"]
    assert np.all(rows.config == M - 2) and np.all(rows.distance > 0)  # the last segment only
    np.testing.assert_allclose(h, rows.distance - (0.9 * clearance), atol=1e-12)
    lin = term.linearize(traj)
    x0 = traj[1:-1].ravel()
    offset = sum(len(c) for kind, c, _ in term.contacts(traj)[:[k for k, _, _ in term.contacts(traj)].index("bulge")])
    g0, _ = term.bulge_gradients(term._query(traj)[0], rows, M)
    n = robot.dof
    A = lin.A.toarray()[offset:offset + len(rows)]
    np.testing.assert_allclose(A[:, (M - 3) * n:(M - 2) * n], g0, atol=1e-12)  # q_{N-1}: the only free one
    np.testing.assert_allclose(lin.A[offset:offset + len(rows)] @ x0 + lin.b[offset:offset + len(rows)], h, atol=1e-12)


def test_endpoint_relaxation_counts_a_point_clouds_boxes_as_one_obstacle():
    """A goal 3 mm from a sensed clump: a row near the goal may meet another box of the same
    cloud (the nearest box changes along the path) and must get the same relaxation; keyed by
    box it asked for the full margin next to a goal that cannot have it."""
    from scopt.terms import EndpointClearance

    robot = scopt.load_robot("point2d")
    grid = np.arange(0.0, 0.04, 0.0025)
    clump = np.array(np.meshgrid(grid, grid, grid)).reshape(3, -1).T  # a 4 cm cube of points
    near = clump + [1.0, -0.02, -0.02]
    beside = clump + [1.0, 0.06, -0.02]  # 4 cm beside it, in y
    world = CollisionWorld(robot, [PointCloud(np.vstack([near, beside]), 0.01, "cloud")])
    face = float(world.distances(np.zeros(2)).distance.min())  # x of the nearest face less the radius, m
    goal = np.array([face - 0.003, 0.0])
    margin, waypoints = 0.01, 12
    need = EndpointClearance(world, np.array([0.0, 0.3]), goal, waypoints, margin, ramp=3)
    row = world.distances(goal, query_distance=0.05)  # one row: the nearest box, in the clump
    beside_boxes = [o for o, ob in enumerate(world.obstacles) if ob.pose[1, 3] > 0.05]
    assert len(row) == 1 and beside_boxes and row.obstacle[0] not in beside_boxes
    row.obstacle = np.array(beside_boxes[:1])  # the same body, now nearest to a box beside the clump
    relaxed = float(need.required(row, np.array([waypoints - 2.0]))[0])  # one waypoint before the goal
    assert relaxed == pytest.approx(0.0015 + margin / 3)


def test_lower_residuals_are_the_rows_without_the_swept_query(panda_world):
    # The SQP rejects a step on `lower_residuals` when it can: they must be a subset of the
    # residuals (so their hinge sum is a lower bound), and a full query after a lower one must
    # give what a full query alone gives, rows and order.
    start = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785])
    goal = np.array([0.9, 0.3, 0.2, -1.6, 0.1, 2.0, 0.5])
    M = 8

    def make():
        return CollisionPenalty(panda_world, start, goal, M, margin=0.05, buffer=0.1, swept=True, self_collision=True)

    rng = np.random.default_rng(11)
    traj = np.linspace(start, goal, M) + np.vstack([np.zeros(7), rng.normal(size=(M - 2, 7)) * 0.1, np.zeros(7)])
    fresh, staged = make(), make()
    lower = staged.lower_residuals(traj)
    kinds = [kind for kind, _, _ in fresh.contacts(traj)]
    assert "swept" in kinds and "discrete" in kinds  # both kinds of row at this trajectory
    full = fresh.residuals(traj)
    want = np.concatenate([h for kind, _, h in fresh.contacts(traj) if kind in ("discrete", "midpoint")])
    np.testing.assert_array_equal(lower, want)
    assert np.maximum(0, lower).sum() <= np.maximum(0, full).sum()
    np.testing.assert_array_equal(staged.residuals(traj), full)  # completed from the lower query
    a, b = staged.linearize(traj), fresh.linearize(traj)
    assert (a.A != b.A).nnz == 0 and np.array_equal(a.b, b.b)
    part = staged.linearize(traj, discrete_only=True)
    assert part.A.shape[0] == len(lower)
    np.testing.assert_allclose(part.A @ traj[1:-1].ravel() + part.b, lower, atol=1e-12)
