"""The allowed collision matrix by sampling (scopt.acm), the rules used without an SRDF, and `scopt acm`."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import REPO, SCENES

import scopt
from scopt.acm import compute_allowed_collisions, default_collisions, srdf_text
from scopt.cli import main
from scopt.collision import CollisionWorld
from scopt.errors import RobotModelError
from scopt.validate import endpoint_report

PANDA = REPO / "scopt" / "robots" / "panda"

# A slider A (x in [0, 1]) carrying a 0.1 m box, next to a fixed bar B covering x >= 0.06: apart at
# the default state x = 0, touching for x > 0.01 (99 % of the states). C is far from both.
SLIDER = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <link name="a"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="b"><collision><origin xyz="0.61 0 0"/><geometry><box size="1.1 0.1 0.1"/></geometry></collision></link>
  <link name="c"><collision><origin xyz="0 5 0"/><geometry><sphere radius="0.1"/></geometry></collision></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="a"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1" velocity="1" effort="1"/></joint>
  <joint name="bar" type="fixed"><parent link="base"/><child link="b"/></joint>
  <joint name="far" type="fixed"><parent link="base"/><child link="c"/></joint>
</robot>
"""


def srdf_reasons(path) -> dict:
    return {frozenset((d.get("link1"), d.get("link2"))): d.get("reason")
            for d in ET.parse(path).getroot().findall("disable_collisions")}


def closed_finger_panda(folder):
    """The shipped Panda with prismatic fingers (0 = closed, the fingers touching), meshes by absolute path."""
    text = (PANDA / "panda.urdf").read_text().replace('filename="meshes/', f'filename="{PANDA}/meshes/')
    root = ET.fromstring(text)
    for joint in root.findall("joint"):
        if joint.get("name") in ("panda_finger_joint1", "panda_finger_joint2"):
            joint.set("type", "prismatic")
            joint.find("origin").set("xyz", "0 0 0.0584")
            ET.SubElement(joint, "limit", lower="0", upper="0.04", velocity="0.2", effort="20")
    path = folder / "panda_closed.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


def test_panda_without_srdf_disables_what_its_srdf_disables_as_adjacent_or_default():
    robot = scopt.load_robot(PANDA / "panda.urdf")  # the URDF alone: no SRDF
    assert not robot.srdf_source
    checked = {frozenset(p) for p in robot.self_collision_pairs()}
    wanted = {p for p, why in srdf_reasons(PANDA / "panda.srdf").items() if why in ("Adjacent", "Default")}
    assert wanted and not wanted & checked
    # what the sampling finds covers the same pairs, with MoveIt's reasons
    reasons = compute_allowed_collisions(robot, samples=300, seed=1)
    assert wanted <= set(reasons)
    assert all(reasons[p] == "Adjacent" for p, why in srdf_reasons(PANDA / "panda.srdf").items() if why == "Adjacent")


def test_closed_fingers_are_disabled_as_default_and_a_scene_goal_is_valid(tmp_path, caplog):
    urdf = closed_finger_panda(tmp_path)
    with caplog.at_level("WARNING", logger="scopt"):
        robot = scopt.load_robot(urdf)
    fingers = frozenset(("panda_leftfinger", "panda_rightfinger"))
    assert robot.auto_disabled.get(fingers) == "Default"  # siblings, in contact when closed
    assert "panda_leftfinger - panda_rightfinger" in caplog.text or "panda_rightfinger - panda_leftfinger" in caplog.text
    assert fingers not in {frozenset(p) for p in robot.self_collision_pairs()}
    # the shipped shelf scene's start and goal (fingers closed) are valid for this robot
    shelf = scopt.load_scene(SCENES / "panda_shelf.yaml")
    problem = scopt.Problem(robot, CollisionWorld(robot, shelf.world.obstacles), np.r_[shelf.start, 0.0],
                            np.r_[shelf.goal, 0.0])
    for report in endpoint_report(problem):
        assert report.valid, report.message()


def test_always_and_never_in_collision_pairs_are_found_by_sampling(tmp_path):
    (tmp_path / "slider.urdf").write_text(SLIDER)
    robot = scopt.load_robot(tmp_path / "slider.urdf")
    # a - b: apart at the default state, so checked; a - c: proven 4.8 m apart whatever the slider does
    assert robot.auto_disabled == {frozenset(("a", "c")): "Never"}
    reasons = compute_allowed_collisions(robot, samples=400, seed=3)
    assert reasons[frozenset(("a", "b"))] == "Always"
    assert reasons[frozenset(("a", "c"))] == "Never"
    assert reasons[frozenset(("b", "c"))] == "Never"
    assert default_collisions(robot) == []


def test_sampling_is_deterministic_with_a_seed():
    robot = scopt.load_robot("panda")
    first = compute_allowed_collisions(robot, samples=150, seed=7)
    assert compute_allowed_collisions(robot, samples=150, seed=7) == first
    assert set(first.values()) <= {"Adjacent", "Default", "Always", "Never"}


def test_sampled_pairs_do_collide_somewhere_unless_never(tmp_path):
    """Pairs not disabled really collide in some random state (FCL), so "Never" is not a default."""
    robot = scopt.load_robot("panda")
    reasons = compute_allowed_collisions(robot, samples=300, seed=0)
    from scopt.acm import LinkCollisions, free_robot, random_states

    free = free_robot(robot)
    kept = [(a, b) for i, a in enumerate(free.collision_links) for b in free.collision_links[i + 1:]
            if frozenset((a, b)) not in reasons]
    assert kept
    hits = LinkCollisions(free, kept).colliding(random_states(free, 300, 0)).any(axis=0)
    assert hits.all()


def test_cli_writes_merges_and_never_overwrites(tmp_path, capsys):
    (tmp_path / "slider.urdf").write_text(SLIDER)
    out = tmp_path / "slider.srdf"
    assert main(["acm", str(tmp_path / "slider.urdf"), "--samples", "200", "--seed", "1", "--out", str(out)]) == 0
    assert "Always" in capsys.readouterr().out
    assert srdf_reasons(out)[frozenset(("a", "b"))] == "Always"
    before = out.read_text()
    assert main(["acm", str(tmp_path / "slider.urdf"), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_text() == before
    # merge into a given SRDF: its group and its own pair (with its reason) stay
    given = tmp_path / "given.srdf"
    given.write_text('<robot name="slider"><group name="arm"><joint name="slide"/></group>'
                     '<disable_collisions link1="b" link2="c" reason="User"/></robot>')
    merged = tmp_path / "merged.srdf"
    assert main(["acm", str(tmp_path / "slider.urdf"), "--srdf", str(given), "--samples", "200",
                 "--out", str(merged)]) == 0
    reasons = srdf_reasons(merged)
    assert reasons[frozenset(("b", "c"))] == "User" and reasons[frozenset(("a", "b"))] == "Always"
    assert ET.parse(merged).getroot().find("group").get("name") == "arm"
    robot = scopt.load_robot(tmp_path / "slider.urdf", srdf=merged)
    assert robot.self_collision_pairs() == []
    assert robot.planning_groups == {"arm": ["slide"]}


def test_srdf_text_is_sorted_by_reason_then_links():
    robot = scopt.load_robot("panda")
    reasons = {frozenset(("panda_link3", "panda_link0")): "Never", frozenset(("panda_link0", "panda_link1")): "Adjacent"}
    lines = [line.strip() for line in srdf_text(robot, reasons).splitlines() if "disable" in line]
    assert lines == ['<disable_collisions link1="panda_link0" link2="panda_link1" reason="Adjacent" />',
                     '<disable_collisions link1="panda_link0" link2="panda_link3" reason="Never" />']


def test_samples_must_be_positive():
    with pytest.raises(RobotModelError, match="samples"):
        compute_allowed_collisions(scopt.load_robot("panda"), samples=0)


# A base sphere A at the origin and a sphere B carried by two revolute joints about z: the first at
# the origin, the second 0.3 m out, B 0.2 m beyond it. |B's centre| = sqrt(0.13 + 0.12 cos q2), so
# the spheres (r = 0.05 each) are 0.1829 m apart at |q2| = 2, 5.8 mm at |q2| = 3.0, 0.51 mm at 3.1.
# The link between them carries a small sphere far above, so A and B are not adjacent.
TWO_JOINTS = """<?xml version="1.0"?>
<robot name="two_joints">
  <link name="a"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="mid"><collision><origin xyz="0.15 0 0.5"/><geometry><sphere radius="0.01"/></geometry></collision></link>
  <link name="b"><collision><origin xyz="0.2 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="j1" type="continuous"><parent link="a"/><child link="mid"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="mid"/><child link="b"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-{q2}" upper="{q2}" velocity="1" effort="1"/></joint>
</robot>
"""


def two_joints(folder, q2: float):
    path = folder / f"two_joints_{q2}.urdf"
    path.write_text(TWO_JOINTS.format(q2=q2))
    return scopt.load_robot(path)


def sampled_min_distance(robot, a: str, b: str, samples: int = 4000) -> float:
    """The smallest distance (m) of links a and b over a seeded grid of states inside the limits."""
    import dataclasses

    from scopt.acm import random_states

    robot = dataclasses.replace(robot, disabled_collisions=set(), collision_bodies=list(robot.collision_bodies))
    world = CollisionWorld(robot, [])  # every pair checked, the proven ones too
    contacts = world.distances(random_states(robot, samples, seed=1), query_distance=1.0)
    links = [{robot.collision_bodies[i].link, robot.collision_bodies[k].link}
             for i, k in zip(contacts.body, contacts.other_body)]
    return min(d for d, pair in zip(contacts.distance, links) if pair == {a, b})


@pytest.mark.parametrize("q2, proven", [(2.0, True), (3.0, True), (3.1, False)])
def test_proven_apart_holds_exactly_when_no_state_comes_within_the_clearance(tmp_path, monkeypatch, q2, proven):
    from scopt.acm import APART_CLEARANCE, proven_apart

    monkeypatch.setenv("SCOPT_CACHE_DIR", str(tmp_path / "cache"))
    robot = two_joints(tmp_path, q2)
    closest = np.sqrt(0.13 + 0.12 * np.cos(q2)) - 0.1  # m, at |q2| = its limit
    assert sampled_min_distance(robot, "a", "b") >= closest - 1e-6
    assert proven_apart(robot, "a", "b") is proven
    assert bool(closest >= APART_CLEARANCE) is proven
    # loaded without an SRDF, a proven pair is disabled as "Never" and not checked; an unproven one is checked
    assert (robot.auto_disabled.get(frozenset(("a", "b"))) == "Never") is proven
    assert (("a", "b") in robot.self_collision_pairs() or ("b", "a") in robot.self_collision_pairs()) is not proven


def test_proven_apart_gives_up_within_its_budget_and_beyond_two_joints(tmp_path, monkeypatch):
    from scopt.acm import proven_apart

    monkeypatch.setenv("SCOPT_CACHE_DIR", str(tmp_path / "cache"))
    robot = two_joints(tmp_path, 3.0)
    assert not proven_apart(robot, "a", "b", budget=10)  # 5.8 mm apart, but not provable in 10 calls
    assert not proven_apart(robot, "a", "b", clearance=0.01)  # not 10 mm apart at |q2| = 3
    assert not proven_apart(robot, "a", "b", max_joints=1)


def test_proven_apart_pairs_are_cached_and_the_cache_is_keyed_by_the_robot(tmp_path, monkeypatch):
    from scopt import acm

    monkeypatch.setenv("SCOPT_CACHE_DIR", str(tmp_path / "cache"))
    robot = two_joints(tmp_path, 3.0)
    assert list((tmp_path / "cache" / "acm").glob("apart-*.json"))
    monkeypatch.setattr(acm, "proven_apart", lambda *a, **k: pytest.fail("the cached proof was not used"))
    assert acm.proven_apart_pairs(robot) == [frozenset(("a", "b"))]
    monkeypatch.undo()
    monkeypatch.setenv("SCOPT_CACHE_DIR", str(tmp_path / "cache"))
    assert acm.proven_apart_pairs(two_joints(tmp_path, 3.1)) == []  # other limits, another entry
