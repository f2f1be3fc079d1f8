"""Output files that are complete or absent: written to a temporary file, then renamed."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from handdyn.errors import InputError


@contextmanager
def atomic_output(path: str | Path, mode: str = "w"):
    """Open a temporary file beside ``path``; on success rename it to ``path``, else delete it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual permissions
    try:
        with os.fdopen(fd, mode, **({"newline": ""} if "b" not in mode else {})) as handle:
            yield handle
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> None:
    with atomic_output(path) as handle:
        handle.write(text)


def check_writable(path: str | Path, overwrite: bool) -> Path:
    """Refuse to replace an existing file unless ``overwrite`` (the CLI's ``--force``)."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError("exists; pass --force to overwrite it", path=str(path))
    if path.is_dir():
        raise InputError("is a directory, expected a file path", path=str(path))
    return path


def check_output_dir(path: str | Path, overwrite: bool) -> Path:
    """Refuse to write into a non-empty directory unless ``overwrite``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError("exists and is not a directory", path=str(path))
    if path.is_dir() and any(path.iterdir()) and not overwrite:
        raise InputError("is not empty; pass --force to overwrite its results", path=str(path))
    return path
