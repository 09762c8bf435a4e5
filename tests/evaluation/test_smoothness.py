"""Smoothness metrics of tool paths (tia experiment smoothness) against paths with known answers."""

import json

import numpy as np

from tia_drake.evaluation.smoothness import path_smoothness, rms_jerk, smoothness_rows, smoothness_table, waypoints


def test_waypoints_of_lines_corners_circles_and_noise():
    t = np.linspace(0, 1, 50)[:, None]
    line = t * np.array([0.3, -0.1, 0.2])
    assert waypoints(line) == 2
    corner = np.concatenate([line, line[-1] + t[1:] * np.array([0.0, 0.2, 0.0])])
    assert waypoints(corner) == 3
    # a circle of radius 0.1 m within 5 mm: a chord's sagitta r (1 - cos(a / 2)) <= 5 mm needs a <= 0.64 rad,
    # so at least ceil(2 pi / 0.64) = 10 chords (11 points); RDP is not optimal but close
    a = np.linspace(0, 2 * np.pi, 400)
    circle = 0.1 * np.stack([np.cos(a), np.sin(a), 0 * a], 1)
    least = int(np.ceil(2 * np.pi / (2 * np.arccos(1 - 0.005 / 0.1)))) + 1
    assert least <= waypoints(circle) <= 2 * least
    rng = np.random.default_rng(0)
    assert waypoints(line + rng.normal(0, 0.001, line.shape)) == 2  # jitter under the tolerance
    assert waypoints(line + rng.normal(0, 0.02, line.shape)) > 20  # a shaky hand's path


def test_rms_jerk_of_a_cubic_is_its_constant_jerk():
    t = np.arange(0, 2, 0.1)
    jerk = np.array([3.0, -4.0, 0.0])  # m/s^3, |jerk| = 5
    points = t[:, None] ** 3 / 6 * jerk + 0.2 * t[:, None]
    np.testing.assert_allclose(rms_jerk(t, points), 5.0, rtol=1e-6)
    assert rms_jerk(t[:3], points[:3]) is None
    path = np.concatenate([t[:, None], points], 1).tolist()
    m = path_smoothness(path)
    np.testing.assert_allclose(m["rms_jerk"], 5.0, rtol=1e-6)
    np.testing.assert_allclose(m["length_m"], np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def test_the_smoothness_table_takes_medians_over_the_episode_folders(tmp_path):
    t = np.arange(0, 3, 0.1)
    straight = [[s, 0.1 * s, 0.0, 0.0] for s in t]
    zigzag = [[s, 0.1 * s, 0.02 * (k % 2), 0.0] for k, s in enumerate(t)]
    for label, paths in (("human_video", [straight, straight, zigzag]), ("baseline", [zigzag, zigzag, straight])):
        for seed, path in enumerate(paths):
            folder = tmp_path / label / "nominal" / f"seed_{seed:04d}"
            folder.mkdir(parents=True)
            (folder / "result.json").write_text(json.dumps({"success": seed != 2, "tool_path_task": path}))
    rows = smoothness_rows({"human_video": tmp_path / "human_video", "baseline": tmp_path / "baseline"})
    assert [r["episodes"] for r in rows] == [3, 3] and [r["successes"] for r in rows] == [2, 2]
    assert rows[0]["waypoints_median"] == 2 and rows[1]["waypoints_median"] == len(t)  # every zigzag corner
    assert rows[0]["rms_jerk_median"] < 1e-9 < rows[1]["rms_jerk_median"]
    assert f"waypoints baseline / human_video: {len(t) / 2:.2f}" in smoothness_table(rows)
