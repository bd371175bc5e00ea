"""The data folder: paths in requests confined to it, its recordings and the calibration
in use."""

from __future__ import annotations

from pathlib import Path

from backend.errors import Conflict, OutsideDataFolder
from core.errors import FormatError
from core.formats.calibfile import Calibration, load_calibration
from core.formats.recording import Recording


def resolve_inside(root: Path, relative: str) -> Path:
    """``root / relative`` if it stays inside ``root`` (no ``..``, no absolute path,
    no symlink out), else :class:`OutsideDataFolder`."""
    if "\x00" in relative or len(relative) > 255 or Path(relative).is_absolute():
        raise OutsideDataFolder("is outside the data folder: give a relative path inside "
                                "it (at most 255 characters, no NUL)")
    try:  # what the file system takes: 255 bytes a name (UTF-8), no lone surrogates
        too_long = any(len(part.encode("utf-8")) > 255 for part in Path(relative).parts)
    except UnicodeEncodeError:
        too_long = True
    if too_long:
        raise OutsideDataFolder("has a name the file system cannot hold (at most 255 "
                                "bytes of UTF-8 a name)")
    base = root.resolve()
    try:
        target = (base / relative).resolve()
    except (OSError, RuntimeError, ValueError):
        raise OutsideDataFolder("cannot be resolved inside the data folder") from None
    if not target.is_relative_to(base):
        raise OutsideDataFolder(f"{relative!r} is outside the data folder")
    return target


def relative_message(message: str, root: Path, *, files: tuple[Path | None, ...] = ()
                     ) -> str:
    """An error message with the data folder's absolute path left out (paths inside it
    relative to it); each of ``files`` (configured files that may lie outside it: the
    calibration, a robot's URDF) named by its file name only."""
    for f in files:
        if f is not None and not _inside(f, root):
            for prefix in sorted({str(f.resolve()), str(f.absolute()), str(f)}, key=len,
                                 reverse=True):
                message = message.replace(prefix, f.name)
    for prefix in sorted({str(root.resolve()), str(root.absolute()), str(root)}, key=len,
                         reverse=True):
        if prefix not in ("", "."):
            message = message.replace(prefix + "/", "").replace(prefix, ".")
    return message


def _inside(path: Path, root: Path) -> bool:
    return path.resolve().is_relative_to(root.resolve())


def recordings(data_dir: Path, recordings_dir: Path) -> list[tuple[str, Recording]]:
    """The readable recording folders under ``recordings_dir``: (path relative to the data
    folder, the opened recording), sorted by path; unreadable folders are left out."""
    out = []
    if recordings_dir.is_dir():
        for folder in sorted(p for p in recordings_dir.iterdir()
                             if (p / "recording.json").is_file()):
            try:
                relative = str(folder.relative_to(data_dir))
                rec = Recording.open(resolve_inside(data_dir, relative), check_images=False)
            except (FormatError, ValueError):
                continue
            out.append((relative, rec))
    return out


def calibration(calibration_file: Path) -> Calibration:
    """The calibration in use: the file in the data folder, else the simulator's
    (:class:`Conflict` when the stored file does not load)."""
    if calibration_file.is_file():
        try:
            return load_calibration(calibration_file)
        except FormatError as exc:
            raise Conflict(f"the stored calibration is invalid: {exc}") from None
    from core.sim.rig import default_rig

    return default_rig().calibration()
