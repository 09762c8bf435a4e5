"""From two-view video of a person using a tool to task-frame tool actions.

Reads files only (videos, cameras.json, the tool mesh): nothing here imports the simulator's
systems, plant or geometry (pydrake.math is used for poses).
"""
