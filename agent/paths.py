"""Where the project's data lives: the shipped models and the shared reference data."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def shared_dir() -> Path:
    """The ``shared/`` folder beside the repository (override with ``ROBOCUP_SHARED``)."""
    env = os.environ.get("ROBOCUP_SHARED")
    return Path(env) if env else REPO_ROOT.parent / "shared"


def traces_dir() -> Path:
    """Recordings of the real rcssserver3d (``shared/traces``)."""
    return shared_dir() / "traces"


def models_dir() -> Path:
    """Shipped ONNX policies and z-predictors (``models/``)."""
    env = os.environ.get("ROBOCUP_MODELS")
    return Path(env) if env else REPO_ROOT / "models"
