"""The `tia` command as a user runs it: main job, playback server, and bad input."""

import json
import socket
import subprocess
import sys
import urllib.request

import pytest

from tia_drake import DIAGRAMS_DIR

TIA = [sys.executable, "-m", "tia_drake.cli"]
PLAYBACK_HEAD = "<!DOCTYPE html>\n<html>\n<head>\n  <meta charset=utf-8>\n  <title>Drake MeshCat</title>\n</head>\n"


def tia(*args, timeout=300):
    return subprocess.run([*TIA, *args], capture_output=True, text=True, timeout=timeout)


def test_simulate_writes_playback_and_result(tmp_path):
    out = tmp_path / "run"
    proc = tia("simulate", str(DIAGRAMS_DIR / "default.yaml"), "--duration", "0.6", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    html = (out / "playback.html").read_text()
    assert "<html" in html.lower() and "meshcat" in html.lower() and len(html) > 100_000
    result = json.loads((out / "result.json").read_text())
    assert result["robot"] == "ur5e" and result["duration_s"] == pytest.approx(0.6)
    assert result["real_time_factor"] > 0
    assert (out / "camera_last.png").stat().st_size > 1000
    assert "real-time factor" in proc.stdout


def test_playback_serves_the_file_on_localhost(tmp_path):
    page = tmp_path / "playback.html"
    page.write_text(PLAYBACK_HEAD + "recorded</html>")
    server = subprocess.Popen([*TIA, "playback", str(page)], stdout=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        url = line.split(" at ")[1].split()[0]
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.read().decode() == PLAYBACK_HEAD + "recorded</html>"
    finally:
        server.terminate()
        server.wait(timeout=10)


def _scenario(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, needle", [
    ("robot: ur10\n", "robot: expected one of"),
    ("tool: sword\n", "tool: expected one of"),
    ("robot: ur5e\nfoo: 1\n", "['foo'] were unknown"),
    ("robot: [ur5e\n", "invalid Scenario YAML"),
])
def test_bad_scenarios_fail_with_one_line_and_write_nothing(tmp_path, text, needle):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text("earlier result")
    proc = tia("simulate", str(_scenario(tmp_path, text)), "--out", str(out))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "bad.yaml" in lines[0]
    assert (out / "result.json").read_text() == "earlier result"
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]


def test_missing_scenario_file(tmp_path):
    proc = tia("simulate", str(tmp_path / "missing.yaml"))
    assert proc.returncode == 2
    assert "missing.yaml: file not found" in proc.stderr.strip()


def test_busy_meshcat_port(tmp_path):
    with socket.socket() as busy:
        busy.bind(("localhost", 0))
        busy.listen()
        port = busy.getsockname()[1]
        path = _scenario(tmp_path, f"meshcat: {{port: {port}}}\nduration: 0.2\n")
        proc = tia("simulate", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert f"meshcat.port: port {port} is busy" in proc.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "out").exists()


def test_playback_of_a_missing_file(tmp_path):
    proc = tia("playback", str(tmp_path / "none.html"))
    assert proc.returncode == 2 and "none.html: file not found" in proc.stderr


@pytest.mark.parametrize("args, needle", [
    (["train", "{tmp}/missing.zarr", "--out", "{tmp}/run"], "missing.zarr: dataset not found"),
    (["simulate", str(DIAGRAMS_DIR / "hammer_ur5e.yaml"), "--checkpoint", "{tmp}/nothing", "--out", "{tmp}/run"],
     "nothing: checkpoint folder not found"),
    (["record-demos", "--task", "juggling", "--episodes", "1", "--out", "{tmp}/run"], "juggling"),
    (["oracle", "juggling", "--seeds", "1"], "unknown task 'juggling'"),
])
def test_policy_commands_fail_with_one_line(tmp_path, args, needle):
    proc = tia(*[a.replace("{tmp}", str(tmp_path)) for a in args])
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert needle in lines[-1] and lines[-1].startswith("tia: error:")
    assert not (tmp_path / "run").exists()


HAMMER_YAML = str(DIAGRAMS_DIR / "hammer_ur5e.yaml")


@pytest.mark.parametrize("args, needle", [  # (seeds out of order, a checkpoint of another task: test_evaluation)
    (["evaluate", HAMMER_YAML, "--policy", "demonstrator", "--seeds", "0-1", "--workers", "0"],
     "--workers 0: expected 1"),
    (["experiment", "shake", "--policy", "demonstrator", "--scenario", HAMMER_YAML, "--ray", "127.0.0.1:1"],
     "--ray 127.0.0.1:1: no Ray cluster reachable there"),
    (["pipeline", "--task", "hammer", "--policy-view", "0,0:30"], "--policy-view '0,0:30': expected TX,TY,TZ:FOV"),
    (["pipeline", "--task", "hammer", "--policy-view", "0,0,0.1:300"], "expected 5 to 120 degrees"),
])
def test_evaluation_commands_fail_with_one_line_and_nothing_else(tmp_path, args, needle):
    """The whole of stderr is the one line (no progress bar started before the check), and nothing is written."""
    proc = tia(*args, "--out", str(tmp_path / "run"))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().startswith("tia: error:") and needle in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "run").exists()


def _blank_episode(demos, frames=(3, 3), name="episode_0000"):
    """An episode folder as `tia collect` writes it, with grey videos (no board in them)."""
    import json

    import cv2
    import numpy as np

    folder = demos / name
    folder.mkdir(parents=True)
    K = [[503.17, 0.0, 319.5], [0.0, 503.17, 239.5], [0.0, 0.0, 1.0]]
    (folder / "cameras.json").write_text(json.dumps({"views": [
        {"name": f"view{v}", "width": 640, "height": 480, "K": K, "distortion": [0.0] * 5} for v in (0, 1)]}))
    (folder / "meta.json").write_text(json.dumps({"task": "hammer", "tool": "hammer"}))
    for v, n in enumerate(frames):
        video = cv2.VideoWriter(str(folder / f"view{v}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (640, 480))
        for _ in range(n):
            video.write(np.full((480, 640, 3), 128, np.uint8))
        video.release()
    return folder


@pytest.mark.parametrize("case, needle", [  # (videos of different lengths or sizes: tests/perception/test_episode.py)
    ("no board", "board (8x6 DICT_4X4_50) is not seen in any of its 3 frames"),
    ("in a worker", "board (8x6 DICT_4X4_50) is not seen in any of its 3 frames"),  # --jobs 2
    ("lengths", "videos differ in length"),
    ("millimetres", "in millimetres"),
    ("lens", "6 distortion coefficients is not a model OpenCV knows"),
])
def test_process_fails_in_one_line_and_leaves_the_earlier_dataset_alone(tmp_path, case, needle):
    """Bad recordings and a millimetre mesh: `tia process` exits 2 with one line naming the file and what
    was expected, and the dataset an earlier run wrote at --out is as it was."""
    import trimesh

    demos = tmp_path / "demos"
    folder = _blank_episode(demos, frames=(3, 5) if case == "lengths" else (3, 3))
    extra = []
    if case == "in a worker":
        _blank_episode(demos, name="episode_0001")
        extra = ["--jobs", "2"]
    if case == "lens":
        cameras = json.loads((folder / "cameras.json").read_text())
        cameras["views"][1]["distortion"] = [0.1] * 6
        (folder / "cameras.json").write_text(json.dumps(cameras))
    out = tmp_path / "hammer.zarr"
    out.mkdir()
    (out / "earlier").write_text("an earlier run's dataset")
    if case == "millimetres":
        trimesh.creation.box((120.0, 30.0, 20.0)).export(tmp_path / "hammer_mm.obj")
        extra = ["--tool-model", str(tmp_path / "hammer_mm.obj")]
    proc = tia("process", str(demos), "--out", str(out), "--quiet", "--segmenter", "colour", *extra)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["earlier"]
    assert (out / "earlier").read_text() == "an earlier run's dataset"


def test_process_workers_start_after_the_parent_ran_opencvs_thread_pool(tmp_path):
    """`tia pipeline` runs OpenCV in its own process (collect) before `process` starts its workers; forked
    workers inherited the pool without its threads and hung in cv2.setNumThreads for ever. Two workers must
    reach the recordings (here: a board-less one, whose error comes back) within the timeout."""
    demos = tmp_path / "demos"
    for name in ("episode_0000", "episode_0001"):
        _blank_episode(demos, name=name)
    script = (
        "import cv2, numpy as np, sys\n"
        "from tia_drake.perception.pipeline import process\n"
        "from tia_drake.perception.task_frame import PerceptionError\n"
        "if __name__ == '__main__':\n"
        "    cv2.setNumThreads(2)\n"
        "    for _ in range(10):\n"
        "        cv2.GaussianBlur(np.zeros((1500, 1500), np.float32), (31, 31), 5)\n"
        "    try:\n"
        "        process(sys.argv[1], sys.argv[2], quiet=True, jobs=2, segmenter='colour')\n"
        "    except PerceptionError as e:\n"
        "        print('perception error:', e)\n")
    (tmp_path / "run.py").write_text(script)
    proc = subprocess.run([sys.executable, str(tmp_path / "run.py"), str(demos), str(tmp_path / "out.zarr")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "is not seen in any of its 3 frames" in proc.stdout, proc.stdout


def _one_line(proc, needle):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tia: error:") and needle in lines[0], proc.stderr


@pytest.mark.parametrize("case, args, needle", [
    ("nan scenario", ["simulate", "{tmp}/bad.yaml", "--out", "{out}"], "bad.yaml: duration: expected a finite number"),
    ("inf transform", ["simulate", "{tmp}/inf.yaml", "--out", "{out}"], "X_WTask.translation[1]: expected a finite"),
    ("negative seed", ["simulate", str(DIAGRAMS_DIR / "default.yaml"), "--seed", "-1", "--out", "{out}"],
     "seed: expected 0 <= seed < 2^32, got -1"),
    ("collect seed", ["collect", "--task", "hammer", "--episodes", "1", "--seed", "-4", "--out", "{out}",
                      "--overwrite"], "--seed -4: expected a seed"),
    ("robot demo seed", ["record-demos", "--task", "hammer", "--episodes", "1", "--seed-start", "-1", "--out", "{out}",
                         "--overwrite"], "--seed-start -1: expected a seed"),
    ("pipeline seed", ["pipeline", "--task", "hammer", "--demo-seed", "-2", "--out", "{out}"],
     "--demo-seed -2: expected a seed"),
    ("nan recipe", ["train", "{tmp}/missing.zarr", "--config", "{tmp}/nan.json", "--out", "{out}"],
     "nan.json: learning_rate: expected a finite number, got nan"),
    ("shake too fast", ["simulate", "{tmp}/shake.yaml", "--out", "{out}"], "base.disturbance"),
    ("not a playback", ["playback", "{out}/result.json"], "result.json: not a playback"),
])
def test_bad_input_is_one_line_and_leaves_earlier_output(tmp_path, case, args, needle):
    """Each bad input of the house issue: exit 2, one stderr line naming the thing and what was expected, and
    the files an earlier run left in the output folder untouched."""
    (tmp_path / "bad.yaml").write_text("duration: .nan\n")
    (tmp_path / "inf.yaml").write_text("X_WTask: {translation: [0.45, .inf, 0.0]}\n")
    (tmp_path / "nan.json").write_text('{"learning_rate": NaN}\n')
    (tmp_path / "shake.yaml").write_text(
        "task: hammer\nbase:\n  disturbance:\n    kind: sinusoid\n    axes: {x: {amplitude: 0.3, frequency: 3.0}}\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text("an earlier result")
    proc = tia(*[a.replace("{tmp}", str(tmp_path)).replace("{out}", str(out)) for a in args])
    _one_line(proc, needle)
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert (out / "result.json").read_text() == "an earlier result"


def test_a_full_disk_is_one_line_and_keeps_the_earlier_result(tmp_path, monkeypatch, capsys):
    """Every write behind `tia simulate`'s outputs goes through a temporary file opened on /dev/full, so the
    kernel itself answers ENOSPC, as on a full disk: one line naming the file, exit 2, the earlier result kept."""
    import os

    import tia_drake.files as files
    from tia_drake.cli import main

    real_mkstemp = files.tempfile.mkstemp

    def full_mkstemp(*a, **k):
        fd, name = real_mkstemp(*a, **k)
        os.close(fd)
        return os.open("/dev/full", os.O_WRONLY), name

    out = tmp_path / "run"
    out.mkdir()
    (out / "result.json").write_text("an earlier result")
    monkeypatch.setattr(files.tempfile, "mkstemp", full_mkstemp)
    code = main(["simulate", str(DIAGRAMS_DIR / "default.yaml"), "--duration", "0.2", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("tia: error:") and "No space left on device" in err[0] and str(out) in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert (out / "result.json").read_text() == "an earlier result"
