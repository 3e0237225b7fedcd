"""Third-party robot descriptions that pip installs: example-robot-data's UR5, Kinova, xArm7.

Each is loaded from its own URDF (package:// URIs resolved through the package search path),
planned in a scene of benchmarks/robots.py (a table and walls) and checked by the dense
validation at a finer resolution than the planner's. Skipped when example-robot-data is not
installed (it is in the `test` extra).
"""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
from conftest import REPO

import scopt
from scopt.cli import main

sys.path.insert(0, str(REPO / "benchmarks"))
import robots as third_party  # noqa: E402

ROBOTS_DIR = third_party.robots_dir()
pytestmark = pytest.mark.skipif(ROBOTS_DIR is None, reason="example-robot-data is not installed "
                                                           "(pip install example-robot-data, or the test extra)")


@pytest.mark.parametrize("name", ["ur5_srdf", "kinova", "xarm7"])
def test_a_third_party_arm_plans_a_valid_path_among_walls(name):
    robot = third_party.load(name, ROBOTS_DIR)
    (problem,) = third_party.problems(robot, "walls", 1, walk=20)
    result = scopt.plan(problem)
    assert result.success, result.message
    fine = scopt.validate(problem, result.positions, resolution=0.004)
    assert fine.valid and fine.min_distance > 0, fine.summary()
    assert np.allclose(result.positions[[0, -1]], [problem.start, problem.goal])


def test_kinova_reads_dae_meshes_and_wraps_its_continuous_joints():
    robot = third_party.load("kinova", ROBOTS_DIR)
    assert all(b.shape.source.endswith(".dae") for b in robot.collision_bodies)
    assert [robot.joint(n).type for n in robot.joint_names].count("continuous") == 3
    assert robot.lower[0] == pytest.approx(-2 * np.pi)  # the limits written on a continuous joint
    (free,) = third_party.problems(robot, "table", 1, walk=5)  # (the SRDF's "arm_up" is outside joint_3's limits)
    start, goal = free.start, free.start.copy()
    goal[0] += 6.0  # the base joint: its equivalent 0.28 rad back is the nearest
    problem = scopt.Problem(robot, free.world, start, goal)
    result = scopt.plan(problem)
    assert result.success, result.message
    assert result.positions[-1, 0] == pytest.approx(goal[0] - 2 * np.pi, abs=1e-6)
    assert np.ptp(result.positions[:, 0]) < 0.3  # turned 0.28 rad, not 6


def test_a_copied_ur5_description_loads_with_package_path(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    urdf = tmp_path / "ur5.urdf"
    shutil.copy(ROBOTS_DIR / "ur_description" / "urdf" / "ur5_robot.urdf", urdf)
    scene = tmp_path / "scene.yaml"
    scene.write_text("robot: {urdf: ur5.urdf}\nstart: [0, -1.57, 1.2, 0, 0, 0]\ngoal: [1, -1.57, 1.2, 0, 0, 0]\n")
    assert main(["inspect", str(scene)]) == 2
    err = capsys.readouterr().err
    assert "mesh file not found: 'package://example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl'" in err
    assert "link[base_link]/collision[0]/mesh[@filename]" in err
    share = ROBOTS_DIR.parent.parent  # .../share: holds the example-robot-data folder
    assert main(["inspect", str(scene), "--package-path", str(share)]) == 0, capsys.readouterr().err
    assert "shoulder_pan_joint" in capsys.readouterr().out


def test_the_example_robot_data_panda_groups_subgroups_and_default_state():
    panda = ROBOTS_DIR / "panda_description"
    urdf, srdf = panda / "urdf" / "panda.urdf", panda / "srdf" / "panda.srdf"
    both = scopt.load_robot(urdf, srdf=srdf, group="arm_and_hand", package_path=[ROBOTS_DIR.parent])
    assert both.joint_names == [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1"]  # the subgroups
    hand = scopt.load_robot(urdf, srdf=srdf, group="hand", package_path=[ROBOTS_DIR.parent])
    assert hand.fixed_positions["panda_joint4"] == pytest.approx(-2.35619)  # the SRDF's "default" state
    # Without an SRDF state, a joint whose limits exclude 0 is held at their middle, as MoveIt's default.
    bare = scopt.load_robot(urdf, joints=["panda_finger_joint1"], package_path=[ROBOTS_DIR.parent])
    assert bare.fixed_positions["panda_joint4"] == pytest.approx(0.5 * (-3.0718 - 0.0698), abs=1e-4)
    assert bare.fixed_positions["panda_joint1"] == 0.0


#: A folded UR5 wrist (rad), found by a seeded search: the forearm's hull swallows wrist_2, the real
#: meshes are 14 mm apart (the case that refused 4 of 14 MotionBenchMaker UR5 problems).
FOLDED_WRIST = [1.009, -2.53, -2.209, -3.776, 5.556, -1.695]


def _fcl_object(geometry, pose):
    import fcl

    return fcl.CollisionObject(geometry, fcl.Transform(pose[:3, :3], pose[:3, 3]))


def _exact_mesh(path):
    """The real triangle mesh as an FCL BVH (FCL's exact triangle-triangle distance)."""
    import fcl

    from scopt.geometry import read_mesh_file

    mesh = read_mesh_file(path, (1.0, 1.0, 1.0))
    model = fcl.BVHModel()
    model.beginModel(len(mesh.vertices), len(mesh.faces))
    model.addSubModel(mesh.vertices, mesh.faces)
    model.endModel()
    return model


def test_the_folded_ur5_wrist_is_free_with_the_decomposition_as_with_the_real_meshes(monkeypatch):
    import fcl

    from scopt.geometry import ConvexMesh
    from scopt.meshes import MAX_PROTRUSION, convex_pieces

    robot = third_party.load("ur5_srdf", ROBOTS_DIR)  # the suite's hulls (decomposition off in conftest)
    frames = robot.forward_kinematics(np.array([FOLDED_WRIST]))[0]
    bodies = {b.link: b for b in robot.collision_bodies}
    pose = {link: frames[robot.link_index(link)] @ bodies[link].origin for link in ("forearm_link", "wrist_2_link")}
    files = {"forearm_link": "forearm.stl", "wrist_2_link": "wrist2.stl"}
    folder = ROBOTS_DIR / "ur_description" / "meshes" / "ur5" / "collision"
    signed = fcl.DistanceRequest(enable_signed_distance=True)

    hulls = fcl.distance(*(_fcl_object(bodies[k].shape.to_fcl(), pose[k]) for k in files), signed, fcl.DistanceResult())
    assert hulls < -0.005  # the hull model calls it a collision (7.9 mm deep)
    exact = [_fcl_object(_exact_mesh(folder / f), pose[k]) for k, f in files.items()]
    assert not fcl.collide(*exact, fcl.CollisionRequest(), fcl.CollisionResult())
    real = fcl.distance(*exact, fcl.DistanceRequest(), fcl.DistanceResult())
    assert real > 0.01  # the real meshes are 14 mm apart

    monkeypatch.setenv("SCOPT_MESH_DECOMPOSITION", "on")
    conversions = {k: convex_pieces(folder / f) for k, f in files.items()}
    for c in conversions.values():
        assert c.method == "decomposition" and c.protrusion <= MAX_PROTRUSION, c.describe()
    pieces = {k: [_fcl_object(ConvexMesh.from_points(v).to_fcl(), pose[k]) for v in c.pieces]
              for k, c in conversions.items()}
    nearest = min(fcl.distance(a, b, signed, fcl.DistanceResult())
                  for a in pieces["forearm_link"] for b in pieces["wrist_2_link"])
    # free, as the real meshes are, and no nearer than they are less the 1 mm each piece may stick out
    assert nearest > 0 and nearest >= real - 2 * MAX_PROTRUSION - 1e-6, (nearest, real)
