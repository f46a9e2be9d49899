"""Registration point for the effect library beyond INTERFACE.md's table.

Each further effect lives in its own module under ``core/effects`` and is added to
``EFFECTS`` here with one line.
"""

from __future__ import annotations

from stewart_emulator.core import registry

EXTRA: dict[str, type] = {}

registry.EFFECTS.update(EXTRA)
