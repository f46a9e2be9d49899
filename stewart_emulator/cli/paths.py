"""Output locations: fresh names that never overwrite, and the ``--json OUT`` writer."""

from __future__ import annotations

import json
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


def write_json(doc: dict, dest: str | None) -> None:
    """Write ``doc`` as indented JSON to ``dest`` ('-': stdout; None or '': nowhere)."""
    if not dest:
        return
    text = json.dumps(doc, indent=2)
    if dest == "-":
        print(text)
    else:
        Path(dest).write_text(text + "\n")
