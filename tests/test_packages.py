"""package:// and file:// URIs through the package search path (scopt.packages)."""

from __future__ import annotations

from pathlib import Path

import pytest

import scopt
from scopt.errors import RobotModelError
from scopt.packages import PackageResolver, split_package_uri

CUBE_OBJ = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"  # a tetrahedron

ARM = """<?xml version="1.0"?>
<robot name="one">
  <link name="base"/>
  <link name="arm"><collision><geometry><mesh filename="{uri}"/></geometry></collision></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


def package(root: Path, folder: str, name: str | None) -> Path:
    """A package folder under root with meshes/cube.obj (and a package.xml naming it, unless None)."""
    pkg = root / folder
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "cube.obj").write_text(CUBE_OBJ)
    if name is not None:
        (pkg / "package.xml").write_text(f"<package format='3'><name>{name}</name><version>1.0.0</version></package>")
    return pkg


def urdf(folder: Path, uri: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "one.urdf"
    path.write_text(ARM.format(uri=uri))
    return path


def test_a_copied_description_fails_with_the_uri_the_field_and_every_place_tried(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    package(tmp_path / "ws" / "src", "arm_description", "arm_description")
    u = urdf(tmp_path / "copied", "package://arm_description/meshes/cube.obj")
    with pytest.raises(RobotModelError) as info:
        scopt.load_robot(u)
    text = str(info.value)
    assert text.startswith(f"{u}: link[arm]/collision[0]/mesh[@filename]: mesh file not found: "
                           "'package://arm_description/meshes/cube.obj'"), text
    assert str(tmp_path / "copied" / "arm_description" / "meshes" / "cube.obj") in text  # a place tried
    assert str(tmp_path / "copied" / "meshes" / "cube.obj") in text and "--package-path" in text


def test_the_search_path_finds_packages_by_package_xml_and_folder_name(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    ws = tmp_path / "ws"
    package(ws / "src" / "robots", "arm_description_v2", "arm_description")  # package.xml names it; 3 levels down
    u = urdf(tmp_path / "copied", "package://arm_description/meshes/cube.obj")
    robot = scopt.load_robot(u, package_path=[ws])
    assert robot.collision_bodies[0].shape.source.endswith("arm_description_v2/meshes/cube.obj")
    # ROS_PACKAGE_PATH, os.pathsep-separated, after package_path
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"{tmp_path / 'nothing'}:{ws}")
    assert scopt.load_robot(u).collision_bodies[0].shape.source.endswith("arm_description_v2/meshes/cube.obj")
    # a folder with the package's name, no package.xml
    other = package(tmp_path / "other", "arm_description", None)
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    found = scopt.load_robot(u, package_path=str(tmp_path / "other")).collision_bodies[0].shape.source
    assert found == str(other / "meshes" / "cube.obj")


def test_a_folder_of_the_package_name_is_found_whatever_its_package_xml_says(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    # as example-robot-data installs: share/example-robot-data/package.xml names example_robot_descriptions
    pkg = package(tmp_path / "share", "arm_description", "arm_descriptions")
    u = urdf(tmp_path / "copied", "package://arm_description/meshes/cube.obj")
    found = scopt.load_robot(u, package_path=[tmp_path / "share"]).collision_bodies[0].shape.source
    assert found == str(pkg / "meshes" / "cube.obj")


def test_a_symlinked_description_finds_its_meshes_above_its_target(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    pkg = package(tmp_path, "arm_description", "arm_description")
    target = urdf(pkg / "urdf", "package://arm_description/meshes/cube.obj")
    (tmp_path / "elsewhere").mkdir()
    link = tmp_path / "elsewhere" / "one.urdf"
    link.symlink_to(target)
    assert scopt.load_robot(link).collision_bodies[0].shape.source == str(pkg / "meshes" / "cube.obj")


def test_three_slashes_file_uris_and_the_folders_above_the_urdf(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    assert split_package_uri("package:///talos_data/meshes/a.stl") == ("talos_data", "meshes/a.stl")
    pkg = package(tmp_path, "arm_description", "arm_description")
    # unpacked as <pkg>/urdf/one.urdf: found above the URDF with no search path
    assert scopt.load_robot(urdf(pkg / "urdf", "package:///arm_description/meshes/cube.obj")).dof == 1
    mesh = pkg / "meshes" / "cube.obj"
    assert scopt.load_robot(urdf(tmp_path / "abs", f"file://{mesh}")).collision_bodies[0].shape.source == str(mesh)
    resolver = PackageResolver(tmp_path / "x", [tmp_path])
    assert resolver("package://arm_description/meshes/cube.obj") == mesh


def test_the_cache_keys_on_the_search_path(tmp_path, monkeypatch):
    from scopt.urdf import cached_robot

    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    package(tmp_path / "ws", "arm_description", "arm_description")
    u = urdf(tmp_path / "copied", "package://arm_description/meshes/cube.obj")
    with pytest.raises(RobotModelError, match="mesh file not found"):
        cached_robot(u)
    assert cached_robot(u, package_path=[tmp_path / "ws"]).dof == 1
