"""Oracle sweeps: each task's demonstrator (or a trained policy) executed by each robot through the deployment diagram.

The oracle is the upper bound every learned policy is read against. A sweep runs the task's
scenario (diagrams/<task>_<robot>.yaml) for seeds 0..N-1 without meshcat, in worker
processes, and tabulates success and completion time beside the paper's numbers.
"""

from __future__ import annotations

import logging
import multiprocessing
import statistics
from dataclasses import dataclass

from tia_drake import DIAGRAMS_DIR
from tia_drake.config import ConfigError
from tia_drake.scenario import load_scenario, replace
from tia_drake.simulate import run_scenario
from tia_drake.tasks import get_task


@dataclass(frozen=True)
class Episode:
    task: str
    robot: str
    tool: str
    seed: int
    success: bool
    completion_time_s: float | None
    real_time_factor: float
    wall_time_s: float
    error: str = ""  # the simulator's error when the episode could not be simulated to its end


def scenario_for(task: str, robot: str):
    path = DIAGRAMS_DIR / f"{task}_{robot}.yaml"
    if not path.is_file():
        raise ConfigError(f"{path}: no scenario for task {task!r} on robot {robot!r}")
    return load_scenario(path)


def run_episode(job: tuple) -> Episode:
    task, robot, tool, seed, checkpoint = job
    logging.getLogger("drake").setLevel(logging.ERROR)  # DiffIK "stuck" notices are expected at contact

    base = scenario_for(task, robot)
    scenario = replace(base, seed=seed, tool=tool or base.tool)
    scenario.meshcat.enabled = False
    if checkpoint:  # the trained policy instead of the demonstrator
        scenario.policy.source, scenario.policy.checkpoint = "checkpoint", str(checkpoint)
    try:
        s = run_scenario(scenario).summary
    except RuntimeError as e:  # the physics diverged (NaN poses): a failed episode, not a failed sweep
        return Episode(task, robot, scenario.tool, seed, False, None, 0.0, 0.0, str(e).splitlines()[0][:200])
    return Episode(task, robot, scenario.tool, seed, bool(s["success"]), s["completion_time_s"], s["real_time_factor"],
                   s["wall_time_s"])


def sweep(tasks: list[str], robots: list[str], seeds: int, jobs: int = 2, progress=None,
          checkpoint: str | None = None, tools: list[str] | None = None) -> list[Episode]:
    """Seeds 0..seeds-1 of every task x robot (x tool: `tools` replaces each scenario's tool, e.g. the pans)."""

    for task in tasks:  # fail before starting workers if a scenario or a tool is wrong
        for robot in robots:
            for tool in tools or [None]:
                base = scenario_for(task, robot)
                replace(base, tool=tool or base.tool).validate()
    work = [(t, r, tool, s, checkpoint) for t in tasks for r in robots for tool in tools or [None]
            for s in range(seeds)]
    results = []
    if jobs <= 1:
        for job in work:
            results.append(run_episode(job))
            progress and progress(results[-1])
        return results
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        for episode in pool.imap(run_episode, work):
            results.append(episode)
            progress and progress(episode)
    return results


def table(results: list[Episode]) -> str:
    rows = [f"{'task':10} {'robot':6} {'tool':10} {'success':>14} {'time median':>12} {'time mean':>10} {'paper':>7} "
            f"{'paper time':>11} {'RTF':>5}"]
    groups = {}
    for e in results:
        groups.setdefault((e.task, e.robot, e.tool), []).append(e)
    for (task, robot, tool), episodes in groups.items():
        ok = [e for e in episodes if e.success]
        times = [e.completion_time_s for e in ok]
        paper = get_task(task).paper
        rate = f"{len(ok)}/{len(episodes)} ({100.0 * len(ok) / len(episodes):.0f}%)"
        median = f"{statistics.median(times):.2f} s" if times else "-"
        mean = f"{statistics.mean(times):.2f} s" if times else "-"
        rtf = statistics.median([e.real_time_factor for e in episodes if not e.error] or [0.0])
        paper_time = f"{paper['completion_time_s']:.1f} s" if paper.get("completion_time_s") else "-"
        rows.append(f"{task:10} {robot:6} {tool:10} {rate:>14} {median:>12} {mean:>10} {paper['success']:>7} "
                    f"{paper_time:>11} {rtf:>5.2f}")
    failed = [f"{e.task}/{e.robot}/{e.tool}/seed {e.seed}" for e in results if not e.success]
    if failed:
        rows.append("failed: " + ", ".join(failed))
    for e in results:
        if e.error:
            rows.append(f"not simulated to the end: {e.task}/{e.robot}/{e.tool}/seed {e.seed}: {e.error}")
    return "\n".join(rows)
