"""PyYAML on demand: `import handeye` does not need it; the YAML readers ask for it here."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Union

from ..errors import InvalidInputError, PoseFileError

INSTALL_HINT = 'install it with `pip install pyyaml` (the "vision" and "ros" extras include it)'


def yaml_module(what: str) -> Any:
    """The yaml module, or an InvalidInputError saying how to install it."""
    try:
        import yaml  # imported lazily on purpose
    except ImportError:
        raise InvalidInputError(f"{what} needs PyYAML to read YAML files; {INSTALL_HINT}") from None
    return yaml


def load_yaml(path: Union[str, Path], what: str = "reading YAML pose files") -> Any:
    """The parsed document, or a PoseFileError naming the file and the line of a syntax error."""
    yaml = yaml_module(what)
    p = str(path)
    try:
        text = Path(p).read_text(encoding="utf-8")
    except OSError as exc:
        raise PoseFileError(p, "", f"cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise PoseFileError(p, "", "is not a UTF-8 text file") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise syntax_error(p, exc) from None


def syntax_error(path: str, exc: Exception) -> PoseFileError:
    """A PyYAML error as a PoseFileError naming the file and the line."""
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return PoseFileError(path, where, f"is not valid YAML ({problem})")
