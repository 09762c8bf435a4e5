"""Evaluation: rollouts of policies and the scoring harnesses that may read the simulator."""
