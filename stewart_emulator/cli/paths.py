"""Output locations that never overwrite: a taken name gets a numbered sibling."""

from __future__ import annotations

from pathlib import Path


def fresh_path(path: str | Path) -> Path:
    """``path`` if it does not exist (or is an empty directory), else ``path_1``, ``path_2`` ..."""
    p = Path(path)
    if not p.exists() or (p.is_dir() and not any(p.iterdir())):
        return p
    i = 1
    while True:
        q = p.with_name(f"{p.name}_{i}")
        if not q.exists():
            return q
        i += 1
