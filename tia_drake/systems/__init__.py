"""Drake LeafSystems of the deployment diagram, one per module."""
