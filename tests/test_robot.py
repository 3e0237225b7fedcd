"""Robot model: FK against hand-composed transforms, Jacobians against finite differences."""

import numpy as np
import pytest

import scopt
from scopt.errors import ModelError, UnknownNameError
from scopt.geometry import rpy_to_matrix
from robots_for_tests import write_tree


def rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    return T


def trans(xyz):
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def origin(xyz, rpy):
    T = trans(xyz)
    T[:3, :3] = rpy_to_matrix(rpy)
    return T


# Panda joint origins copied from the URDF by hand (xyz, rpy).
PANDA_ORIGINS = [
    ([0, 0, 0.333], [0, 0, 0]),
    ([0, 0, 0], [-np.pi / 2, 0, 0]),
    ([0, -0.316, 0], [np.pi / 2, 0, 0]),
    ([0.0825, 0, 0], [np.pi / 2, 0, 0]),
    ([-0.0825, 0.384, 0], [-np.pi / 2, 0, 0]),
    ([0, 0, 0], [np.pi / 2, 0, 0]),
    ([0.088, 0, 0], [np.pi / 2, 0, 0]),
]


def panda_hand_by_hand(q):
    T = np.eye(4)
    for (xyz, rpy), qi in zip(PANDA_ORIGINS, q):
        T = T @ origin(xyz, rpy) @ rot([0, 0, 1], qi)
    T = T @ trans([0, 0, 0.107])  # link8
    return T @ rot([0, 0, 1], -np.pi / 4)  # hand


@pytest.fixture(scope="module")
def panda():
    return scopt.load_robot("panda")


def test_panda_group_and_limits(panda):
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert np.allclose(panda.lower[:4], [-2.9671, -1.8326, -2.9671, -3.1416])
    assert np.allclose(panda.upper[3], 0.0873)
    assert np.allclose(panda.velocity_limits, [2.3925] * 4 + [2.8710] * 3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_panda_fk_matches_hand_composition(panda, seed):
    q = np.random.default_rng(seed).uniform(panda.lower, panda.upper)
    frames = panda.forward_kinematics(q)
    assert frames.shape == (len(panda.link_names), 4, 4)
    hand = frames[panda.link_index("panda_hand")]
    assert np.allclose(hand, panda_hand_by_hand(q), atol=1e-9)


def test_panda_ready_pose_hand_position(panda):
    ready = [panda.group_states["ready"][j] for j in panda.joint_names]
    p = panda.link_position(ready, "panda_hand")
    assert np.allclose(p, [0.3069, 0.0, 0.5903], atol=2e-3)


def test_batched_fk_equals_single_calls(panda):
    Q = np.random.default_rng(3).uniform(panda.lower, panda.upper, size=(5, 7))
    batch = panda.forward_kinematics(Q)
    assert batch.shape == (5, len(panda.link_names), 4, 4)
    for k in range(5):
        assert np.allclose(batch[k], panda.forward_kinematics(Q[k]))


def _fd_jacobian(robot, q, link, point, eps=1e-6):
    J = np.zeros((3, robot.dof))
    for j in range(robot.dof):
        dq = np.zeros(robot.dof)
        dq[j] = eps
        J[:, j] = (robot.link_position(q + dq, link, point) - robot.link_position(q - dq, link, point)) / (2 * eps)
    return J


@pytest.mark.parametrize("link", ["panda_link3", "panda_link6", "panda_hand", "panda_rightfinger"])
def test_panda_jacobian_matches_finite_differences(panda, link):
    rng = np.random.default_rng(7)
    Q = rng.uniform(panda.lower, panda.upper, size=(3, 7))
    point = [0.03, -0.02, 0.05]
    J = panda.point_jacobian(Q, link, point)
    assert J.shape == (3, 3, 7)
    for k in range(3):
        assert np.allclose(J[k], _fd_jacobian(panda, Q[k], link, point), atol=1e-6)


def test_tree_with_prismatic_continuous_fixed_and_mimic(tmp_path):
    robot = scopt.load_robot(write_tree(tmp_path))
    assert robot.joint_names == ["waist", "shoulder_l", "shoulder_r", "slider"]
    assert np.isinf(robot.lower[0])  # continuous
    q = np.array([0.4, -0.7, 0.9, 0.2])
    # Left branch by hand.
    torso = trans([0, 0, 0.5]) @ rot([0, 0, 1], q[0])
    left = torso @ origin([0, 0.2, 0.1], [0.3, 0, 0]) @ rot([0, 1, 0], q[1])
    left_tip = left @ origin([0.4, 0, 0], [0, 0, 0.5])
    # Right branch: revolute, then prismatic, then the mimic joint (2 * shoulder_l + 0.1).
    right = torso @ origin([0, -0.2, 0.1], [0, 0.2, 0]) @ rot([1, 0, 0], q[2])
    slide = right @ trans([0.1, 0, 0]) @ trans([0, 0, q[3]])
    mimic = slide @ trans([0, 0, 0.1]) @ rot([1, 0, 0], 2.0 * q[1] + 0.1)
    frames = robot.forward_kinematics(q)
    for name, T in [("left_tip", left_tip), ("slide", slide), ("mimic_link", mimic)]:
        assert np.allclose(frames[robot.link_index(name)], T, atol=1e-12), name
    for link in ("left_tip", "slide", "mimic_link"):
        J = robot.point_jacobian(q, link, [0.1, 0.05, -0.02])
        assert np.allclose(J, _fd_jacobian(robot, q, link, [0.1, 0.05, -0.02]), atol=1e-6), link


def test_unknown_link_lists_the_valid_ones(panda):
    with pytest.raises(KeyError, match="panda_hand"):
        panda.link_index("gripper")


def test_shipped_panda_kinematics_equal_the_source_urdf(panda, shared_data_path):
    source = scopt.load_robot(shared_data_path / "panda" / "panda.urdf", srdf=shared_data_path / "panda" / "panda.srdf")
    assert source.link_names == panda.link_names
    assert source.all_joint_names == panda.all_joint_names
    for name in panda.all_joint_names:
        a, b = source.joint(name), panda.joint(name)
        assert a.type == b.type and a.parent == b.parent and a.child == b.child
        assert np.allclose(a.origin, b.origin) and np.allclose(a.axis, b.axis)
        assert (a.lower, a.upper, a.velocity) == (b.lower, b.upper, b.velocity)
    assert panda.disabled_collisions == source.disabled_collisions


def test_self_collision_pairs_exclude_srdf_and_adjacent(panda):
    pairs = {frozenset(p) for p in panda.self_collision_pairs()}
    assert frozenset(("panda_link0", "panda_link1")) not in pairs  # adjacent and in the SRDF
    assert frozenset(("panda_hand", "panda_link7")) not in pairs  # SRDF
    assert frozenset(("panda_hand", "panda_leftfinger")) not in pairs  # rigidly attached
    assert frozenset(("panda_link0", "panda_hand")) in pairs


def test_cached_robots_are_copies_and_parse_the_srdf_once(tmp_path, monkeypatch):
    import scopt.urdf as urdf_module
    from test_scenes import tree_robot

    urdf, srdf = tree_robot(tmp_path)
    calls = []
    parse = urdf_module.parse_srdf
    monkeypatch.setattr(urdf_module, "parse_srdf", lambda *a: calls.append(a) or parse(*a))
    first = urdf_module.cached_robot(urdf, srdf)
    second = urdf_module.cached_robot(urdf, srdf, group="all")
    assert len(calls) == 1  # one parse serves every group
    assert first.joint_names == ["shoulder_l", "shoulder_r"] and first.planning_groups.keys() == {"arms", "all"}
    assert second.joint_names == ["waist", "shoulder_l", "shoulder_r", "slider"]
    first.set_fixed_positions({"waist": 0.3})
    assert urdf_module.cached_robot(urdf, srdf).fixed_positions == {"waist": 0.0, "slider": 0.0}  # their own copy
    assert urdf_module.with_planning_group(first, "arms") is first
    with pytest.raises(scopt.RobotModelError, match="groups of tree: arms, all"):
        urdf_module.with_planning_group(first, "legs")
    with pytest.raises(scopt.RobotModelError, match="no SRDF groups"):
        urdf_module.with_planning_group(urdf_module.cached_robot(urdf), "arms")


def test_model_errors_name_what_was_expected(panda):
    with pytest.raises(ModelError, match="7 columns"):
        panda.forward_kinematics([0.0, 0.0])
    with pytest.raises(UnknownNameError, match="unknown joint 'elbow'; joints of panda: panda_joint1"):
        panda.set_fixed_positions({"elbow": 0.1})
    with pytest.raises(UnknownNameError, match="panda_joint1") as info:
        panda.joint("elbow")
    assert str(info.value).startswith("unknown joint")  # not quoted like a plain KeyError
    with pytest.raises(UnknownNameError, match="links of panda with geometry"):
        scopt.CollisionWorld(panda, [], links=["gripper"])
    box = scopt.Obstacle("b", scopt.Box((1, 1, 1)))
    with pytest.raises(ModelError, match="used more than once: 'b'"):
        scopt.CollisionWorld(panda, [box, box])


def test_jacobian_cross_product_is_numpys_bit_for_bit():
    from scopt.robot import _cross

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 50, 7, 3))
    assert np.array_equal(_cross(a, b), np.cross(a, b))



@pytest.mark.parametrize("axis", [(1, 0, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1), (0.6, 0.0, 0.8), (0.48, 0.6, 0.64),
                                  (-0.0, 0.0, 1.0), (0.0, -0.0, -1.0), (-0.0, -0.0, 1.0)])
def test_axis_angle_transforms_are_the_full_formula_bit_for_bit(axis):
    # (Signed zeros in the axis too: each axis's recipe is kept by its bytes, -0.0 == 0.0 as a float.)
    # The joint rotations leave out products with a +0.0 coefficient; the result must be the
    # full Rodrigues formula's, every bit (signed zeros included): planar scenes meet FCL's
    # EPA in exact ties, and a last-bit change there made plans differ between processes.
    from scopt.robot import _axis_angle_transforms

    x, y, z = (float(v) for v in np.asarray(axis, float) / np.linalg.norm(axis))
    angles = np.concatenate([np.random.default_rng(2).uniform(-7, 7, 200), [0.0, -0.0, np.pi, -np.pi, np.pi / 2]])
    c, s = np.cos(angles), np.sin(angles)
    C = 1 - c
    want = np.zeros((len(angles), 4, 4))
    want[:, 0, 0], want[:, 0, 1], want[:, 0, 2] = c + x * x * C, x * y * C - z * s, x * z * C + y * s
    want[:, 1, 0], want[:, 1, 1], want[:, 1, 2] = y * x * C + z * s, c + y * y * C, y * z * C - x * s
    want[:, 2, 0], want[:, 2, 1], want[:, 2, 2] = z * x * C - y * s, z * y * C + x * s, c + z * z * C
    want[:, 3, 3] = 1.0
    got = _axis_angle_transforms(np.array([x, y, z]), angles)
    assert got.tobytes() == want.tobytes()


def _ball_points(rng, centre, radius, count=200):
    """Points within `radius` of `centre` (3,), on the sphere and inside it."""
    v = rng.normal(size=(count, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return centre + v * radius * np.sqrt(rng.uniform(0.3, 1.0, size=(count, 1)))


def _lever_arm_holds(robot, rng, moving, seen_from, centre, radius, steps=30, scale=0.05):
    """Largest ratio (<= 1 when the bound holds) of the motion of points near `centre` in
    link `moving`'s frame, seen from link `seen_from`, to sum |dq| arm over random steps."""
    arms = robot.lever_arms(moving, seen_from, centre, radius)[:, 0]
    pts = _ball_points(rng, centre, radius)
    worst = 0.0
    for _ in range(steps):
        q0 = rng.uniform(np.maximum(robot.lower, -3), np.minimum(robot.upper, 3))
        q1 = q0 + rng.uniform(-scale, scale, size=robot.dof)
        seen = []
        for q in (q0, q1):
            F = robot.forward_kinematics(q)
            Tm, Ts = F[moving], F[seen_from]
            x = pts @ Tm[:3, :3].T + Tm[:3, 3]
            seen.append((x - Ts[:3, 3]) @ Ts[:3, :3])
        moved = np.linalg.norm(seen[1] - seen[0], axis=1).max()
        bound = float(np.abs(q1 - q0) @ arms)
        worst = max(worst, moved / bound if bound > 0 else (np.inf if moved > 1e-12 else 0.0))
    return arms, worst


def test_lever_arms_bound_how_far_a_body_moves_seen_from_another_link():
    """Between two configurations a point near a body moves, seen from another link (or the
    world), at most sum_j |dq_j| arm_j: on the Panda every collision body from the world and
    from every other link's frame, and joints that do not lie between them have arm 0."""
    robot = scopt.load_robot("panda")
    rng = np.random.default_rng(11)
    bodies = robot.collision_bodies
    ratios = []
    for b in bodies[::2]:
        centre = b.origin[:3, :3] @ b.sphere_center + b.origin[:3, 3]
        for other in (0, bodies[0].link_index, bodies[-1].link_index, bodies[len(bodies) // 2].link_index):
            arms, worst = _lever_arm_holds(robot, rng, b.link_index, other, centre, b.sphere_radius, steps=8)
            assert worst <= 1.0 + 1e-9
            ratios.append(worst)
            if other == b.link_index:
                assert np.all(arms == 0.0)
    # link7 seen from link5: only joints 6 and 7 lie between them
    arms = robot.lever_arms(robot.link_index("panda_link7"), robot.link_index("panda_link5"), np.zeros(3), 0.1)[:, 0]
    assert np.all(arms[:5] == 0.0) and np.all(arms[5:] > 0.0)
    assert np.median([r for r in ratios if r > 0]) > 0.1  # a bound, not a wild one


@pytest.mark.parametrize("name", ["planar2r", "point2d"])
def test_lever_arms_bound_the_shipped_small_robots(name):
    """The same bound on the shipped planar arm (revolute) and point robot (prismatic joints:
    arm 1 per joint), every body from the world and from every other body's link."""
    robot = scopt.load_robot(name)
    rng = np.random.default_rng(2)
    bodies = robot.collision_bodies
    for b in bodies:
        centre = b.origin[:3, :3] @ b.sphere_center + b.origin[:3, 3]
        for other in {0, *(c.link_index for c in bodies)}:
            arms, worst = _lever_arm_holds(robot, rng, b.link_index, other, centre, b.sphere_radius, steps=10)
            assert np.all(np.isfinite(arms)) and worst <= 1.0 + 1e-9


def test_lever_arms_on_a_tree_with_a_mimic_and_a_prismatic_joint(tmp_path):
    """Across the tree's branches (torso -> left, torso -> right -> slide -> mimic_link): the
    mimic's multiplier counts, a moving prismatic joint has arm 1 on the far side and no
    finite bound for a lever across it; held, its travel is part of the lever."""
    urdf = write_tree(tmp_path)
    robot = scopt.load_robot(urdf)  # waist, shoulder_l, shoulder_r, slider
    rng = np.random.default_rng(4)
    mimic, left = robot.link_index("mimic_link"), robot.link_index("left_tip")
    slide = robot.link_index("slide")
    arms, worst = _lever_arm_holds(robot, rng, slide, left, np.array([0.05, 0.0, 0.02]), 0.05)
    assert worst <= 1.0 + 1e-9 and arms[3] == 1.0 and arms[0] == 0.0  # the waist moves both alike
    arms = robot.lever_arms(mimic, left, np.zeros(3), 0.05)[:, 0]
    assert np.isinf(arms[2])  # shoulder_r's lever crosses the moving slider
    held = scopt.load_robot(urdf, joints=["waist", "shoulder_l", "shoulder_r"], fixed_positions={"slider": 0.2})
    arms, worst = _lever_arm_holds(held, rng, held.link_index("mimic_link"), held.link_index("left_tip"),
                                   np.array([0.0, 0.03, 0.0]), 0.05)
    assert worst <= 1.0 + 1e-9 and np.all(np.isfinite(arms))
    # the mimic turns at twice shoulder_l's rate: shoulder_l's arm includes that
    alone = held.lever_arms(held.link_index("mimic_link"), held.link_index("slide"), np.zeros(3), 0.05)[:, 0]
    assert alone[1] == pytest.approx(2.0 * 0.05) and alone[0] == alone[2] == 0.0
