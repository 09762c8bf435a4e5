"""The paper's tasks behind one interface (tia_drake.tasks.base.Task)."""

from tia_drake.tasks.base import Task
from tia_drake.tasks.flip import PanFlip
from tia_drake.tasks.hammer import Hammer
from tia_drake.tasks.scoop import Scoop
from tia_drake.tasks.soccer import Soccer
from tia_drake.tasks.wine import WineBalance

TASKS: dict[str, Task] = {t.name: t for t in (Hammer(), Soccer(), Scoop(), PanFlip("egg"), PanFlip("bun"),
                                               PanFlip("patty"), WineBalance())}


def get_task(name: str) -> Task:
    if name not in TASKS:
        raise KeyError(f"unknown task {name!r}; expected one of {sorted(TASKS)}")
    return TASKS[name]
