"""Signed distances against the analytic sphere; the kinematics against the
CONTRACT's test vector and the Jacobian against central differences."""

import math

import numpy as np
import pytest

import cannula


def sphere_scene(center, radius):
    return cannula.load_scene({
        "units": "cm",
        "robot": {"tubes": [{"radius_of_curvature": 10, "max_length": 20},
                            {"radius_of_curvature": 5, "max_length": 20}]},
        "start": {"position": [0, 0, 0], "direction": [0, 0, 1], "reference": [1, 0, 0]},
        "obstacles": [{"type": "sphere", "center": center, "radius": radius, "name": "ball"},
                      {"type": "sphere", "center": [0, 0, -50], "radius": 1.0}],
    })


def test_sphere_distances_are_analytic():
    center, radius = np.array([1.0, -2.0, 3.5]), 1.25
    scene = sphere_scene(center.tolist(), radius)
    rng = np.random.default_rng(4)
    points = rng.uniform(-5, 5, size=(200, 3))
    points[0] = center  # deepest inside
    d = cannula.signed_distances(scene, points)
    assert d.shape == (200, 2)
    expected = np.linalg.norm(points - center, axis=1) - radius
    np.testing.assert_allclose(d[:, 0], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d[:, 1], np.linalg.norm(points - [0, 0, -50], axis=1) - 1.0,
                               rtol=0, atol=1e-12)
    assert d[0, 0] == pytest.approx(-radius, abs=1e-12)
    assert scene.obstacle_names[0] == "ball"
    # a list of points and an empty array work too
    assert cannula.signed_distances(scene, [[1.0, -2.0, 3.5]]).shape == (1, 2)
    assert cannula.signed_distances(scene, np.zeros((0, 3))).shape == (0, 2)


def test_contract_test_vector():
    # CONTRACT section 1: tubes r = 10, 5; q = (5 pi, 0, 2.5 pi, 0) -> (15, 0, 5)
    scene = sphere_scene([0, 0, -50], 1.0)
    q = np.array([5 * math.pi, 0.0, 2.5 * math.pi, 0.0])
    np.testing.assert_allclose(cannula.tip(scene, q), [15, 0, 5], atol=1e-9)
    q[1] = q[3] = math.pi / 2
    np.testing.assert_allclose(cannula.tip(scene, q), [0, 15, 5], atol=1e-9)
    points = cannula.backbone(scene, q, spacing=0.1)
    np.testing.assert_allclose(points[0], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(points[-1], [0, 15, 5], atol=1e-9)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert steps.max() <= 0.1 + 1e-12
    # the chords sum to just under the arc length 7.5 pi
    assert 7.5 * math.pi - 1e-3 < steps.sum() <= 7.5 * math.pi + 1e-9


@pytest.mark.parametrize("path", ["example.json", "nitinol-bending.json"])
def test_jacobian_matches_central_differences(example_path, path):
    scene = cannula.load_scene(example_path.parent / path)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = np.empty(scene.dof)
        q[0::2] = rng.uniform(1, 6, scene.dof // 2)  # exposed lengths
        q[1::2] = rng.uniform(0, 2 * math.pi, scene.dof // 2)
        J = cannula.jacobian(scene, q)
        assert J.shape == (3, scene.dof)
        numeric = np.empty_like(J)
        for i in range(scene.dof):
            h = 1e-6
            e = np.zeros(scene.dof)
            e[i] = h
            numeric[:, i] = (cannula.tip(scene, q + e) - cannula.tip(scene, q - e)) / (2 * h)
        np.testing.assert_allclose(J, numeric, rtol=0, atol=1e-5)
