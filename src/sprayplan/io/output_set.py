"""A set of output files written as a whole: into a temporary folder beside the output
folder, then moved in. A failed run leaves neither the folder nor any of its files behind.

``check_out_dir`` runs before any long work, so that a bad ``--out`` fails in a second,
not after the solve.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import InputError, Option


def _existing_parent(path: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    return p


def check_out_dir(out: str | os.PathLike[str], names: Iterable[str] = (),
                  field: str = Option("out")) -> Path:
    """Raise InputError (one line) unless ``out`` can receive the files ``names``: it is a
    folder or can be made one, it is writable, and no ``out/name`` is a folder."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path} exists and is not a folder", field=field)
    anchor = _existing_parent(path)
    if not anchor.is_dir():
        raise InputError(f"{anchor} is not a folder, so {path} cannot be made", field=field)
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise InputError(f"cannot write to {anchor} (permission denied)", field=field)
    if path.is_dir():
        for name in names:
            if (path / name).is_dir():
                raise InputError(f"{path / name} is a folder; the output file "
                                 f"{name} cannot replace it", field=field)
    try:  # permissions can lie (read-only mounts, ACLs): try for real
        fd, probe = tempfile.mkstemp(dir=anchor, prefix=".sprayplan-probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise InputError(f"cannot write to {anchor}: {e.strerror or e}", field=field) from None
    return path


@contextlib.contextmanager
def output_set(out: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a fresh temporary folder; when the block ends without error its files are
    moved into ``out`` (the folder is created, or renamed into place whole when ``out``
    does not exist yet), else the temporary folder is removed. Files keep their modes;
    the folder gets the usual mode (0777 less the umask)."""
    target = Path(out)
    anchor = target.parent if target.parent != Path("") else Path(".")
    anchor.mkdir(parents=True, exist_ok=True)
    # os.mkdir gives the usual mode (0777 less the umask); mkdtemp would give 0700
    tmp = anchor / f".{target.name}.{uuid.uuid4().hex[:12]}.tmp"
    tmp.mkdir()
    try:
        yield tmp
        if not target.exists():
            os.replace(tmp, target)
            return
        names = sorted(p.name for p in tmp.iterdir())
        for name in names:
            if (target / name).is_dir():
                raise InputError(f"{target / name} is a folder; the output file {name} "
                                 "cannot replace it", field=Option("out"))
        for name in names:
            os.replace(tmp / name, target / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


__all__ = ["check_out_dir", "output_set"]
