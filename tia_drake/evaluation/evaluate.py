"""`tia evaluate`: a policy's rollouts of a scenario over seeds and robustness conditions.

Every rollout is one seeded episode of the deployment diagram (the same seed and condition give the
same episode, wherever it runs), in local worker processes or as Ray tasks on a cluster. Each writes
`<out>/<condition>/seed_NNNN/result.json` (the simulator's summary plus the tool's task-frame path); the
run writes `summary.json` and `summary.md` (success k/n with a Wilson 95 % interval, completion time),
`paths.png` (the tool's XY paths in the task frame) and `success.png` (success by condition), and the
playbacks of the seeds asked for.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import re
import socket
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tia_drake.config import ConfigError
from tia_drake.evaluation.conditions import Conditions
from tia_drake.evaluation.plots import plot_paths, plot_success
from tia_drake.files import write_atomic
from tia_drake.scenario import load_scenario, replace
from tia_drake.simulate import run_scenario, write_run

DEMONSTRATOR = "demonstrator"  # --policy value: the task's scripted demonstrator (the oracle), no checkpoint


class EvaluationError(ConfigError):
    """A bad evaluation request; the message names the option and what was expected."""


@dataclass(frozen=True)
class Rollout:
    scenario: str  # the scenario YAML
    policy: str  # a checkpoint folder, or DEMONSTRATOR
    seed: int
    conditions: Conditions = field(default_factory=Conditions)
    out: str = ""  # the episode's folder
    playback: bool = False


def parse_seeds(text: str) -> list[int]:
    """'A-B' (inclusive) or 'A' -> the seeds."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", str(text))
    if not m:
        raise EvaluationError(f"--seeds {text!r}: expected A-B (inclusive, e.g. 0-19) or one seed")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) is not None else a
    if b < a:
        raise EvaluationError(f"--seeds {text}: out of order (expected A-B with A <= B, e.g. {b}-{a})")
    return list(range(a, b + 1))


def policy_provenance(checkpoint: str | Path) -> dict:
    """What a checkpoint was trained on: {'task', 'robot', 'source'} from the dataset attributes training
    stored beside the normaliser (robot None: human video, for any robot)."""
    path = Path(checkpoint) / "normalizer.json"
    if not path.is_file():
        raise EvaluationError(f"--policy {checkpoint}: not a checkpoint folder (expected {path.name}, config.json, "
                              f"model.safetensors from `tia train`)")
    try:
        attrs = json.loads(path.read_text()).get("dataset_attrs", {})
    except (ValueError, AttributeError):
        raise EvaluationError(f"{path}: not valid JSON; a truncated or corrupt checkpoint?") from None
    return {"task": attrs.get("task"), "robot": attrs.get("robot"), "source": attrs.get("source", "unknown")}


def check_policy(policy: str, scenario_path: str | Path) -> dict:
    """The scenario, checked against the policy: a checkpoint trained for another task or robot is refused.
    Returns the checkpoint's provenance ({} for the demonstrator)."""
    scenario = load_scenario(scenario_path)
    if policy == DEMONSTRATOR:
        if scenario.task == "none":
            raise EvaluationError(f"{scenario_path}: task 'none' has no demonstrator; name a task scenario")
        return {}
    made = policy_provenance(policy)
    if made["task"] is not None and made["task"] != scenario.task:
        raise EvaluationError(f"--policy {policy}: trained for task {made['task']!r}; {scenario_path} is task "
                              f"{scenario.task!r}")
    if made["robot"] is not None and made["robot"] != scenario.robot:
        raise EvaluationError(f"--policy {policy}: trained on robot {made['robot']!r} demonstrations; "
                              f"{scenario_path} drives robot {scenario.robot!r}")
    return made


def run_rollout(rollout: Rollout) -> dict:
    """One episode; writes its result.json (and playback.html when asked) and returns the result."""
    logging.getLogger("drake").setLevel(logging.ERROR)  # DiffIK "stuck" notices are expected at contact

    scenario = rollout.conditions.apply(replace(load_scenario(rollout.scenario), seed=rollout.seed))
    scenario.meshcat.enabled = rollout.playback
    if rollout.policy != DEMONSTRATOR:
        scenario.policy.source, scenario.policy.checkpoint = "checkpoint", str(rollout.policy)
    path: list[list[float]] = []

    def record(station, context):
        p = station.diagram.GetOutputPort("X_TaskTool_measured").Eval(context).translation()  # a RigidTransform
        path.append([round(context.get_time(), 4), *np.round(p, 5).tolist()])

    base = {"scenario": rollout.scenario, "policy": rollout.policy, "seed": rollout.seed,
            "conditions": rollout.conditions.to_dict(), "condition": rollout.conditions.label()}
    try:
        run = run_scenario(scenario, on_step=record)
    except RuntimeError as e:  # the physics diverged: a failed episode, not a failed evaluation
        result = {**base, "success": False, "completion_time_s": None, "error": str(e).splitlines()[0][:300],
                  "tool_path_task": path}
        write_atomic(Path(rollout.out) / "result.json", json.dumps(result, indent=1) + "\n")
        return result
    run.summary.update(base)
    run.summary["tool_path_task"] = path  # [t, x, y, z] of the tool frame in the task frame, per policy step
    out = Path(rollout.out)
    out.mkdir(parents=True, exist_ok=True)
    write_run(run, out)
    return run.summary


def _reachable(address: str, timeout: float = 3.0) -> None:
    """Fails fast, with one line, where nothing listens at a Ray address (ray.init would retry for minutes)."""
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise EvaluationError(f"--ray {address}: expected HOST:PORT (or ray://HOST:PORT, or 'local')")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as e:
        raise EvaluationError(f"--ray {address}: no Ray cluster reachable there ({e.strerror or e})") from None


def _map_ray(rollouts: list[Rollout], address: str, progress=None) -> list[dict]:
    try:
        import ray
    except ImportError:
        raise EvaluationError("--ray: Ray is not installed (python3 -m pip install -e '.[ray]')") from None
    if address != "local":
        _reachable(address)
    started = not ray.is_initialized()
    if started:
        ray.init(address=None if address == "local" else address, include_dashboard=False, log_to_driver=False,
                 **({"num_cpus": 2} if address == "local" else {}))
    try:
        task = ray.remote(num_cpus=1)(run_rollout)
        pending = {task.remote(r): i for i, r in enumerate(rollouts)}
        results: list[dict | None] = [None] * len(rollouts)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            i = pending.pop(done[0])
            results[i] = ray.get(done[0])
            progress and progress(results[i])
        return results
    finally:
        if started:
            ray.shutdown()


def check_runner(workers: int, ray_address: str | None = None) -> None:
    """One line for a worker count below one or a Ray address where nothing listens, before anything runs."""
    if not isinstance(workers, int) or workers < 1:
        raise EvaluationError(f"--workers {workers}: expected 1 or more worker processes")
    if ray_address and ray_address != "local":
        _reachable(ray_address)


def run_all(rollouts: list[Rollout], workers: int = 2, ray_address: str | None = None, progress=None) -> list[dict]:
    """Results in the order of `rollouts` (each is deterministic, so the order they finish in does not matter)."""
    check_runner(workers, ray_address)
    if ray_address:
        return _map_ray(rollouts, ray_address, progress)
    results = []
    if workers == 1 or len(rollouts) == 1:
        for r in rollouts:
            results.append(run_rollout(r))
            progress and progress(results[-1])
        return results
    with multiprocessing.get_context("spawn").Pool(min(workers, len(rollouts))) as pool:
        for result in pool.imap(run_rollout, rollouts):
            results.append(result)
            progress and progress(result)
    return results


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a success rate k/n (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def summarise(results: list[dict]) -> list[dict]:
    """One row per condition: success k/n, its Wilson 95 % interval, completion time of the successes."""
    rows = []
    for label in dict.fromkeys(r["condition"] for r in results):
        group = [r for r in results if r["condition"] == label]
        ok = [r for r in group if r.get("success")]
        times = [r["completion_time_s"] for r in ok if r.get("completion_time_s") is not None]
        low, high = wilson_interval(len(ok), len(group))
        rows.append({"condition": label, "episodes": len(group), "successes": len(ok),
                     "success_rate": round(len(ok) / len(group), 4), "ci95": [round(low, 4), round(high, 4)],
                     "completion_time_mean_s": round(statistics.mean(times), 3) if times else None,
                     "completion_time_median_s": round(statistics.median(times), 3) if times else None,
                     "failed_seeds": [r["seed"] for r in group if not r.get("success")],
                     "errors": {r["seed"]: r["error"] for r in group if r.get("error")}})
    return rows


def summary_table(rows: list[dict]) -> str:
    lines = ["| condition | success | 95 % CI | completion time mean (s) | median (s) | failed seeds |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        mean = "-" if r["completion_time_mean_s"] is None else f"{r['completion_time_mean_s']:.2f}"
        median = "-" if r["completion_time_median_s"] is None else f"{r['completion_time_median_s']:.2f}"
        lines.append(f"| {r['condition']} | {r['successes']}/{r['episodes']} ({100 * r['success_rate']:.0f} %) | "
                     f"{100 * r['ci95'][0]:.0f}-{100 * r['ci95'][1]:.0f} % | {mean} | {median} | "
                     f"{', '.join(map(str, r['failed_seeds'])) or '-'} |")
    return "\n".join(lines)


def folder_name(conditions: Conditions) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", conditions.label()).strip("_")


def evaluate(scenario: str | Path, policy: str, seeds: list[int], conditions: list[Conditions], out: str | Path,
             workers: int = 2, ray_address: str | None = None, playback_seeds: tuple[int, ...] = (),
             progress=None) -> list[dict]:
    """Every seed under every condition; writes the episodes, the summary and the plots under `out`."""

    if not seeds:
        raise EvaluationError("--seeds: no seeds to run")
    made = check_policy(policy, scenario)
    out = Path(out)
    labels = [c.label() for c in conditions]
    if len(set(labels)) != len(labels):
        raise EvaluationError(f"conditions: two are the same ({labels})")
    rollouts = [Rollout(str(scenario), str(policy), s, c, str(out / folder_name(c) / f"seed_{s:04d}"),
                        s in playback_seeds) for c in conditions for s in seeds]
    results = run_all(rollouts, workers, ray_address, progress)
    rows = summarise(results)
    summary = {"scenario": str(scenario), "policy": str(policy), "policy_trained_on": made, "seeds": seeds,
               "conditions": rows}
    write_atomic(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    write_atomic(out / "summary.md", f"# Evaluation of {policy} on {scenario}\n\nseeds {seeds[0]}-{seeds[-1]}\n\n"
                                     f"{summary_table(rows)}\n")
    write_atomic(out / "paths.png", plot_paths(results))
    write_atomic(out / "success.png", plot_success(rows))
    return rows
