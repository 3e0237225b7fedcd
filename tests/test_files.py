"""The one atomic writer: no silent overwrite, never over an input, a folder or a device."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
from conftest import SCENES
from test_cli_plan import one_error_line

from scopt import Result
from scopt.cli import main
from scopt.errors import OutputError, ScoptError
from scopt.files import check_output_path, write_text


def test_write_text_refuses_to_overwrite_unless_asked(tmp_path):
    path = tmp_path / "a.txt"
    write_text(path, "one\n")
    with pytest.raises(OutputError, match="file exists") as info:
        write_text(path, "two\n")
    assert info.value.kind == "exists" and info.value.path == str(path)
    assert path.read_text() == "one\n"
    write_text(path, "three\n", overwrite=True)
    assert path.read_text() == "three\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]  # no temporary file left behind
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask  # not the private mode of a temporary file


def test_failed_write_leaves_nothing(tmp_path):
    from scopt.files import write_atomic

    def fail(tmp):
        with open(tmp, "w") as fh:
            fh.write("half")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        write_atomic(tmp_path / "b.txt", fail)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("overwrite", [False, True])
def test_never_over_an_input_a_folder_or_a_device(tmp_path, overwrite):
    scene = tmp_path / "scene.yaml"
    scene.write_text("robot: point2d\n")
    for path, kind in [(scene, "input"), (tmp_path, "not_regular"), ("/dev/null", "not_regular"),
                       (tmp_path / "missing" / "x.json", "no_folder")]:
        with pytest.raises(OutputError) as info:
            check_output_path(path, overwrite=overwrite, inputs=[None, scene])
        assert info.value.kind == kind, path
    assert scene.read_text() == "robot: point2d\n"


def test_result_to_json_does_not_overwrite_silently(tmp_path):
    result = Result(np.zeros((3, 2)), ["a", "b"], "converged", True)
    path = tmp_path / "r.json"
    text = result.to_json(path)
    assert path.read_text() == text + "\n"
    with pytest.raises(ScoptError, match="file exists"):
        result.to_json(path)
    result.to_json(path, overwrite=True)


def test_cli_never_writes_over_its_input_or_a_device(tmp_path, capsys):
    scene = tmp_path / "scene.yaml"
    scene.write_text((SCENES / "lesson_point.yaml").read_text())
    before = scene.read_text()
    assert main(["plan", str(scene), "--out", str(scene), "--force"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(scene) in line and "input file" in line and "--out" in line
    assert scene.read_text() == before
    assert main(["plan", str(scene), "--out", "/dev/null", "--force"]) == 2
    assert "not a regular file" in one_error_line(capsys.readouterr().err)
    assert main(["bench", str(scene), "--csv", str(scene), "--force", "-q"]) == 2
    assert "input file" in one_error_line(capsys.readouterr().err)
