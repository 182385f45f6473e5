"""What ships inside the package, so that an installed wisp-hmi (a wheel, ``pip install .``)
works from any folder: the default gesture model (``models/default.onnx`` with its model
card, made by ``python -m training.default_model``) and the example profiles
(``profiles/*.toml``). The project's top-level ``models/`` and ``profiles/`` folders are
links to these."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

DEFAULT_MODEL = "default"
DEFAULT_PROFILE = "head-mouse"


def _folder(name: str) -> Path:
    return Path(str(files(__name__) / name))


def model_path(name: str = DEFAULT_MODEL) -> Path:
    """The bundled model of that name (``default``)."""
    return _folder("models") / f"{name}.onnx"


def profiles_folder() -> Path:
    """The folder of the example profiles."""
    return _folder("profiles")


def example_profiles() -> list[str]:
    """The example profiles' names (file stems), sorted."""
    return sorted(p.stem for p in profiles_folder().glob("*.toml"))
