"""tia_drake: Tool-as-Interface (Chen et al., CoRL 2025) as a Drake systems diagram."""

from pathlib import Path

__version__ = "0.1.0"

# The repository's models/ folder (package://tia_drake/...). The project is installed
# editable (`pip install -e .`), so the models sit beside the package.
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
DIAGRAMS_DIR = Path(__file__).resolve().parent.parent / "diagrams"
