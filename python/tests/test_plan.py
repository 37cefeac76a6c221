"""The module plans as the command line does: same scene, target and seed,
same plan JSON (timing aside); batches as `cannula batch`; threads from
Python give the serial answers."""

import concurrent.futures
import json
import subprocess

import numpy as np
import pytest

import cannula

TIMING = {"time_s"}


def without_timing(row):
    return {k: v for k, v in row.items() if k not in TIMING}


def cli_plan(exe, scene, *args):
    run = subprocess.run([str(exe), "plan", str(scene), "--quiet", *args],
                         capture_output=True, text=True)
    assert run.returncode in (0, 3), run.stderr
    return json.loads(run.stdout)


@pytest.mark.parametrize("seed", [3, 11])
def test_plan_equals_cli(cannula_exe, example_path, seed):
    scene = cannula.load_scene(str(example_path))
    mine, backbone = cannula.plan(scene, seed=seed)
    theirs = cli_plan(cannula_exe, example_path, "--seed", str(seed))
    assert without_timing(mine) == without_timing(theirs)
    assert mine["status"] == "success"
    assert backbone.ndim == 2 and backbone.shape[1] == 3 and len(backbone) > 2
    # the backbone ends at the plan's tip and starts at the entry
    np.testing.assert_allclose(backbone[-1], mine["tip"], atol=1e-9)
    np.testing.assert_allclose(backbone[0], [10, 10, 0], atol=1e-12)


def test_overrides_equal_a_scene_with_them(cannula_exe, example_path, tmp_path):
    # plan(scene, target, **overrides) == `cannula plan` of the scene with
    # those keys in its planner block (spheres only: the copy plans alike)
    target = [12.0, 11.5, 9.5]
    overrides = {"method": "paper", "restarts": 2, "seed": 5, "tolerance": 0.25}
    mine, _ = cannula.plan(str(example_path), target, **overrides)
    assert mine["method"] == "paper" and mine["restarts"] == 2
    doc = json.loads(example_path.read_text())
    doc["planner"].update(overrides)
    copy = tmp_path / "example.json"
    copy.write_text(json.dumps(doc))
    theirs = cli_plan(cannula_exe, copy, "--target=12,11.5,9.5")
    assert theirs["scene"] == str(copy)
    drop = TIMING | {"scene"}
    assert {k: v for k, v in mine.items() if k not in drop} == \
        {k: v for k, v in theirs.items() if k not in drop}
    from_dict, _ = cannula.plan(cannula.load_scene(doc, path=str(example_path)), target)
    assert without_timing(from_dict) == without_timing(mine)


def test_overrides_change_the_plan(example_path):
    scene = cannula.load_scene(example_path)
    # The global stage's starts come first, in addition to the random ones.
    a, _ = cannula.plan(scene, restarts=3, global_starts=1)
    assert a["restarts"] == 1 + 3
    b, _ = cannula.plan(scene, restarts=5, global_starts=0)
    assert b["restarts"] == 5


def test_batch_equals_cli(cannula_exe, example_path, tmp_path):
    out = tmp_path / "rows.jsonl"
    run = subprocess.run([str(cannula_exe), "batch", str(example_path), "-o", str(out),
                          "--threads", "2", "--seed", "4"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    theirs = [json.loads(line) for line in out.read_text().splitlines()]
    mine = cannula.batch(str(example_path), threads=2, seed=4)
    assert len(mine) == 4
    assert [without_timing(r) for r in mine] == [without_timing(r) for r in theirs]
    assert [r["job"] for r in mine] == [0, 1, 2, 3]
    serial = cannula.batch(str(example_path), threads=1, seed=4)
    assert [without_timing(r) for r in serial] == [without_timing(r) for r in mine]


def test_python_threads_give_the_serial_answers(example_path):
    scene = cannula.load_scene(example_path)
    targets = list(scene.targets)
    serial = [without_timing(cannula.plan(scene, t)[0]) for t in targets]
    with concurrent.futures.ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(lambda t: without_timing(cannula.plan(scene, t)[0]),
                                 targets * 2))
    assert threaded == serial * 2
    # distinct scene objects, planned at once, agree too
    with concurrent.futures.ThreadPoolExecutor(max_workers=4) as pool:
        fresh = list(pool.map(
            lambda t: without_timing(cannula.plan(cannula.load_scene(example_path), t)[0]),
            targets))
    assert fresh == serial


def test_scene_from_dict_with_numpy_values(example_path):
    doc = json.loads(example_path.read_text())
    doc["target"] = np.array(doc["target"])
    doc["obstacles"][0]["radius"] = np.float64(doc["obstacles"][0]["radius"])
    scene = cannula.load_scene(doc, path=str(example_path))
    assert scene.name == "example" and scene.dof == 6
    assert scene.obstacle_names == ["vessel", "nerve", "ventricle", "artery", "sinus", "gland"]
    np.testing.assert_array_equal(scene.target, [11.0, 9.0, 14.0])
    assert scene.targets.shape == (4, 3)
    a, _ = cannula.plan(scene, seed=2)
    b, _ = cannula.plan(str(example_path), seed=2)
    assert without_timing(a) == without_timing(b)


def test_free_entry_plan_equals_cli_and_starts_at_its_entry(cannula_exe):
    # CONTRACT section 7: the planner chooses the entry; the backbone starts there
    from conftest import SOURCE
    wall = SOURCE / "assets" / "free_entry" / "wall.json"
    mine, backbone = cannula.plan(str(wall), seed=2)
    theirs = cli_plan(cannula_exe, wall, "--seed", "2")
    assert without_timing(mine) == without_timing(theirs)
    assert "start" in mine
    np.testing.assert_allclose(backbone[0], mine["start"]["position"], atol=1e-9)
    np.testing.assert_allclose(backbone[-1], mine["tip"], atol=1e-9)
