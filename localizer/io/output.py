"""Output folders written atomically: a temporary sibling, renamed into place at the end."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from localizer.errors import DatasetError


@contextmanager
def atomic_output_dir(out_dir: str | Path, force: bool) -> Iterator[Path]:
    """Yield a temporary sibling folder that replaces ``out_dir`` only if the block
    succeeds; on any error it is removed and an existing ``out_dir`` stays as it was. An
    existing ``out_dir`` without ``force``: DatasetError, before anything is written."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not force:
        raise DatasetError(f"{out_dir} exists; pass --force to replace it")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_dir.parent / f".{out_dir.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
    if out_dir.exists():
        out_dir.rename(old)
    tmp.rename(out_dir)
    shutil.rmtree(old, ignore_errors=True)
