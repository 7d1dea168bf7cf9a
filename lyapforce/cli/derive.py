"""``lyapforce derive``: not implemented yet (placeholder so the CLI assembles)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the ``derive`` command to ``app`` (nothing yet)."""
    return None
