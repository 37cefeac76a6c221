"""Bad input raises: InputError (a ValueError) naming the file and the key,
ValueError for arrays of the wrong shape."""

import json

import numpy as np
import pytest

import cannula


def test_missing_file(tmp_path):
    missing = tmp_path / "nope.json"
    with pytest.raises(cannula.InputError) as e:
        cannula.load_scene(missing)
    assert str(missing) in str(e.value)
    assert isinstance(e.value, ValueError)


def test_invalid_json(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x",\n "robot": [}')
    with pytest.raises(cannula.InputError, match=str(bad)):
        cannula.load_scene(bad)


def test_wrong_typed_key_names_file_and_key(example_path, tmp_path):
    doc = json.loads(example_path.read_text())
    doc["robot"]["tubes"][1]["max_length"] = "long"
    with pytest.raises(cannula.InputError) as e:
        cannula.load_scene(doc, path="mine.json")
    message = str(e.value)
    assert message.startswith("mine.json: ")
    assert "robot.tubes[1].max_length" in message


def test_missing_obstacle_file_names_it(example_path, tmp_path):
    doc = json.loads(example_path.read_text())
    doc["obstacles"].append({"type": "mesh", "file": "absent.stl"})
    scene = cannula.load_scene(doc, path=str(tmp_path / "s.json"))
    with pytest.raises(cannula.InputError, match="absent.stl"):
        cannula.plan(scene)


def test_unknown_planner_override(example_path):
    with pytest.raises(cannula.InputError, match=r"planner\.restart\b"):
        cannula.plan(str(example_path), restart=3)


def test_bad_planner_override_value(example_path):
    with pytest.raises(cannula.InputError, match=r"planner\.restarts"):
        cannula.plan(str(example_path), restarts=0)
    with pytest.raises(cannula.InputError, match=r"planner\.method"):
        cannula.plan(str(example_path), method="magic")


def test_wrong_shapes(example_path):
    scene = cannula.load_scene(example_path)
    with pytest.raises(ValueError, match="target"):
        cannula.plan(scene, [1.0, 2.0])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        cannula.signed_distances(scene, np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        cannula.signed_distances(scene, np.zeros(3))
    with pytest.raises(ValueError, match="6 values"):
        cannula.tip(scene, np.zeros(5))
    with pytest.raises(ValueError, match="6 values"):
        cannula.jacobian(scene, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="targets"):
        cannula.batch(scene, targets=np.zeros((2, 4)))


def test_scene_without_target(example_path):
    doc = json.loads(example_path.read_text())
    del doc["target"], doc["targets"]
    scene = cannula.load_scene(doc)
    with pytest.raises(cannula.InputError, match="target"):
        cannula.plan(scene)
    with pytest.raises(cannula.InputError, match="targets"):
        cannula.batch(scene)


def test_not_a_scene():
    with pytest.raises(TypeError):
        cannula.load_scene(42)
