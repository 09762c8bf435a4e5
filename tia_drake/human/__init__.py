"""Simulated human demonstrations: a hand holding the tool, filmed by two RGB cameras."""
