"""``seamteach check FOLDER``: a recording validated, every frame decoded."""

from __future__ import annotations

from pathlib import Path

import typer

from backend.cli._console import console, progress
from core.errors import FormatError


def check_recording(recording: Path) -> None:
    """Validate a recording folder and decode every frame (``seamteach check FOLDER``)."""
    from core.formats.recording import Recording

    try:
        rec = Recording.open(recording)
        with progress() as bar:
            task = bar.add_task("decoding", total=len(rec))
            for i in range(len(rec)):
                rec.image(i)
                bar.update(task, advance=1)
    except FormatError as exc:
        console.print(f"[red]invalid:[/] {exc}")
        raise typer.Exit(1) from None
    lights = [f.light for f in rec.frames]
    console.print(f"ok: {len(rec)} frames ({lights.count('led')} LED, "
                  f"{lights.count('laser')} laser), {rec.image_size[0]}×{rec.image_size[1]} px, "
                  f"{rec.fps:g} fps")
