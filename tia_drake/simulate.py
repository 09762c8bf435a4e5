"""Runs a scenario's deployment diagram and writes its playback and result summary."""

import json
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.systems.analysis import Simulator

from tia_drake.config import ConfigError
from tia_drake.files import write_atomic
from tia_drake.scenario import Scenario
from tia_drake.station import MakeStation, Station

# A view that frames the robot, the table and the task frame (world coordinates).
_VIEW_EYE = np.array([1.25, -1.05, 0.85])
_VIEW_TARGET = np.array([0.30, 0.0, 0.25])


class MeshcatPortBusy(ConfigError):
    pass


def MakeMeshcat(port: int) -> Meshcat:
    """A meshcat server on localhost only; port 0 picks a free one."""
    try:
        return Meshcat(MeshcatParams(host="localhost", port=port))
    except RuntimeError as e:
        raise MeshcatPortBusy(f"meshcat.port: port {port} is busy or cannot be bound on localhost ({e})") from None


@dataclass
class RunResult:
    summary: dict
    station: Station
    context: object  # the root context at the end of the run
    playback_html: str | None
    last_image: np.ndarray | None


def tracking_statistics(times: np.ndarray, errors: np.ndarray, start: float) -> dict:
    """RMS, 95th percentile and max of the tool pose error (mm, degrees) from `start` on."""
    keep = times >= start
    if not np.any(keep):
        return {"samples": 0}
    pos_mm, rot_deg = 1000.0 * errors[0, keep], np.degrees(errors[1, keep])
    return {
        "samples": int(keep.sum()),
        "from_time_s": float(start),
        "position_rms_mm": float(np.sqrt(np.mean(pos_mm**2))),
        "position_p95_mm": float(np.percentile(pos_mm, 95)),
        "position_max_mm": float(pos_mm.max()),
        "rotation_rms_deg": float(np.sqrt(np.mean(rot_deg**2))),
        "rotation_p95_deg": float(np.percentile(rot_deg, 95)),
        "rotation_max_deg": float(rot_deg.max()),
    }


def run_scenario(scenario: Scenario, *, record: bool | None = None, progress=None, meshcat: Meshcat | None = None,
                 source=None, on_step=None) -> RunResult:
    """Builds and simulates `scenario` in steps of one policy period (0.1 s by default).

    `progress(t)` is called after every step; `on_step(station, context)` at t = 0 and after
    every step, before the episode may end (robot-demo recording reads the ports there).
    """
    scenario.validate()
    record = scenario.meshcat.enabled and scenario.meshcat.record if record is None else record
    if meshcat is None and scenario.meshcat.enabled:
        meshcat = MakeMeshcat(scenario.meshcat.port)
    station = MakeStation(scenario=scenario, meshcat=meshcat, source=source)
    if meshcat is not None:
        meshcat.SetCameraPose(_VIEW_EYE, _VIEW_TARGET)
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.SetInitialState(context)
    if record and station.visualizer is not None:
        station.visualizer.StartRecording(set_transforms_while_recording=False)
    wall_start = time.perf_counter()
    simulator.Initialize()
    options = scenario.task_options
    perturbation = None
    dt = 1.0 / scenario.policy.rate
    steps = int(np.ceil(scenario.duration / dt - 1e-9))
    if on_step is not None:
        on_step(station, context)
    for k in range(1, steps + 1):
        simulator.AdvanceTo(min(k * dt, scenario.duration))
        if progress is not None:
            progress(context.get_time())
        if on_step is not None:
            on_step(station, context)
        if station.task is None:
            continue
        if perturbation is None and 0 <= options.perturb_time <= context.get_time():
            perturbation = {"time_s": context.get_time(), **station.Perturb(
                context, np.random.default_rng([scenario.seed, 4242]))}
        status = station.TaskStatus(context)
        if status["success"] and options.stop_after_success >= 0 and \
                context.get_time() >= status["completion_time_s"] + options.stop_after_success and \
                (perturbation is not None or options.perturb_time < 0):
            break
    wall = time.perf_counter() - wall_start
    simulated = context.get_time()

    log = station.tracking_log.FindLog(context)
    summary = {
        "robot": scenario.robot,
        "tool": scenario.tool,
        "task": scenario.task,
        "seed": scenario.seed,
        "success": None,  # task "none": nothing to succeed at
        "completion_time_s": None,
        "duration_s": float(simulated),
        "wall_time_s": float(wall),
        "real_time_factor": float(simulated / wall),
        "compensate_base_motion": scenario.control.compensate_base_motion,
        "action_frame": scenario.control.action_frame,
        "base_disturbance": scenario.base.disturbance.kind,
        "tracking_error_in_task_frame": tracking_statistics(log.sample_times(), log.data(), scenario.metrics_start),
    }
    if station.task is not None:
        summary.update(station.TaskStatus(context))
        monitor_context = station.monitor.GetMyContextFromRoot(context)
        summary["task_metrics"] = station.task.metrics(station.monitor.object_states(monitor_context))
        summary["episode"] = station.episode
        summary["perturbation"] = perturbation
        summary["paper"] = station.task.paper
    html = None
    if record and station.visualizer is not None:
        station.visualizer.StopRecording()
        station.visualizer.PublishRecording()
        html = meshcat.StaticHtml()
    last_image = None
    if station.cameras:
        port = station.diagram.GetOutputPort(f"{station.cameras[0].name}_masked_rgb")
        last_image = np.array(port.Eval(context))
    return RunResult(summary, station, context, html, last_image)


def write_run(result: RunResult, out_dir: Path) -> list[Path]:
    """Writes result.json, playback.html and the last masked camera frame into `out_dir`."""
    written = []
    if result.playback_html is not None:
        write_atomic(out_dir / "playback.html", result.playback_html)
        written.append(out_dir / "playback.html")
    if result.last_image is not None:
        ok, png = cv2.imencode(".png", cv2.cvtColor(result.last_image, cv2.COLOR_RGB2BGR))
        if ok:
            write_atomic(out_dir / "camera_last.png", png.tobytes())
            written.append(out_dir / "camera_last.png")
    write_atomic(out_dir / "result.json", json.dumps(result.summary, indent=2) + "\n")
    written.append(out_dir / "result.json")
    return written
