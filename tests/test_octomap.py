"""OctoMap streams: our decoder against python-fcl's OctoMap reader, pruned leaves, bad
streams, and a MoveIt PlanningScene's world.octomap read as an obstacle."""

import copy

import numpy as np
import pytest
import yaml

import scopt
from scopt.errors import ModelError, SceneError
from scopt.octomap import OctreeObstacle, decode_octree, encode_octree, leaves_to_cells


def random_cells(seed, count=800):
    return np.unique(np.random.default_rng(seed).integers(-15, 15, (count, 3)), axis=0)


def test_stream_round_trip():
    cells = random_cells(0)
    lows, sizes = decode_octree(encode_octree(cells))
    assert np.all(sizes == 1)
    np.testing.assert_array_equal(np.unique(leaves_to_cells(lows, sizes), axis=0), cells)


def test_our_stream_reads_the_same_in_octomap_itself():
    # python-fcl builds its OcTree with OctoMap's own readBinaryData: the distances of a probe
    # sphere to that tree and to our boxes of the same stream agree, so both read the same cells.
    import fcl

    data = encode_octree(random_cells(1))
    r = 0.01
    tree = fcl.CollisionObject(fcl.OcTree(r, data=np.frombuffer(data, np.int8).tolist()), fcl.Transform())
    boxes = OctreeObstacle("t", data, r).boxes()
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    rng = np.random.default_rng(2)
    for centre in rng.uniform(-0.4, 0.4, (25, 3)):
        centre[0] = np.sign(centre[0]) * (0.2 + abs(centre[0]))  # outside the cells' cube
        ours = np.linalg.norm(centre - np.clip(centre, boxes[:, 0], boxes[:, 1]), axis=1).min() - 0.02
        probe = fcl.CollisionObject(fcl.Sphere(0.02), fcl.Transform(centre))
        assert fcl.distance(probe, tree, request, fcl.DistanceResult()) == pytest.approx(ours, abs=1e-6)


def test_pruned_leaf_covers_its_whole_cube():
    # Root -> child 0 inner, 13 times, down to a node of 8 cells a side whose child 7 is an
    # occupied leaf of 4 cells a side (a pruned node).
    stream = bytes([0b11, 0]) * 13 + bytes([0, 0b10 << 6])
    lows, sizes = decode_octree(stream)
    assert sizes.tolist() == [4]
    np.testing.assert_array_equal(lows[0], [-32768 + 4] * 3)
    assert len(leaves_to_cells(lows, sizes)) == 64


@pytest.mark.parametrize("stream, words", [(bytes([0b11, 0]), "truncated"), (bytes([0b10, 0, 7]), "bytes after"),
                                           (bytes([0b11, 0]) * 17, "deeper than 16")])
def test_bad_streams(stream, words):
    with pytest.raises(ModelError, match=words):
        decode_octree(stream)


PANDA_SCENE = {
    "robot_model_name": "panda",
    "fixed_frame_transforms": [{"transform": {"translation": [0, 0, 0], "rotation": [0, 0, 0, 1]},
                                "child_frame_id": "world"}],
    "world": {"collision_objects": [], "octomap": {
        "header": {"frame_id": "world"},
        "origin": {"position": {"x": 0.5, "y": 0.0, "z": 0.3}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
        "octomap": {"binary": True, "id": "OcTree", "resolution": 0.02, "data": []}}},
}
PANDA_REQUEST = {
    "group_name": "panda_arm",
    "start_state": {"joint_state": {
        "name": [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"],
        "position": [0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.065, 0.065]}},
    "goal_constraints": [{"joint_constraints": [{"joint_name": f"panda_joint{i}", "position": v}
                                                for i, v in zip(range(1, 8), [0.5, -0.785, 0, -2.356, 0, 1.571, 0.785])]}],
}


def moveit_pair(tmp_path, octomap_changes):
    scene = copy.deepcopy(PANDA_SCENE)
    scene["world"]["octomap"]["octomap"].update(octomap_changes)
    s, r = tmp_path / "scene.yaml", tmp_path / "request.yaml"
    s.write_text(yaml.safe_dump(scene))
    r.write_text(yaml.safe_dump(PANDA_REQUEST))
    return s, r


def test_moveit_world_octomap_becomes_an_obstacle(tmp_path):
    block = np.stack(np.meshgrid(np.arange(5), np.arange(-5, 5), np.arange(3), indexing="ij"), -1).reshape(-1, 3)
    data = np.frombuffer(encode_octree(block), np.int8).tolist()  # int8, as MoveIt's YAML has it
    s, r = moveit_pair(tmp_path, {"data": data})
    problem = scopt.load_scene(s, request=r)
    boxes = problem.world.obstacles
    assert boxes and all(o.name.startswith("<octomap>/") for o in boxes)
    lo = np.min([o.pose[:3, 3] - np.array(o.shape.size) / 2 for o in boxes], axis=0)
    hi = np.max([o.pose[:3, 3] + np.array(o.shape.size) / 2 for o in boxes], axis=0)
    np.testing.assert_allclose(lo, [0.5, -0.1, 0.3], atol=1e-9)  # whole cells, placed by the origin
    np.testing.assert_allclose(hi, [0.6, 0.1, 0.36], atol=1e-9)
    assert sum(np.prod(o.shape.size) for o in boxes) == pytest.approx(len(block) * 0.02 ** 3)


@pytest.mark.parametrize("changes, field", [({"binary": False}, "world.octomap.octomap.binary"),
                                            ({"id": "ColorOcTree"}, "world.octomap.octomap.id"),
                                            ({"data": [3, 999]}, "world.octomap.octomap.data"),
                                            ({"data": [3, 0]}, "world.octomap.octomap")])
def test_bad_moveit_octomap(tmp_path, changes, field):
    s, r = moveit_pair(tmp_path, changes)
    with pytest.raises(SceneError, match=field.replace(".", r"\.")):
        scopt.load_scene(s, request=r)
