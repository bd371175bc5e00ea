"""The idle camera's live picture: the camera is opened while someone watches, its newest
LED and laser frames are kept (:class:`core.teach.preview.LatestFrames`), and it is closed
again when nobody has watched for a few seconds or a session needs it (:meth:`stop`)."""

from __future__ import annotations

from collections.abc import Callable

from core.camera.source import CameraSource
from core.teach.preview import WatchedPreview
from core.teach.sources import SourceFailed


class CameraPreview(WatchedPreview):
    """A camera's frames while watched (see the module). ``opener`` opens the camera as a
    source (called in the worker thread, again after a failure, ``retry_s`` later)."""

    kind = "basler"
    workpiece = None  # a camera shows a real part: no true shape

    def __init__(self, opener: Callable[[], CameraSource], name: str,
                 retry_s: float = 2.0) -> None:
        super().__init__()
        self.opener, self.name, self.retry_s = opener, name, retry_s
        self._source: CameraSource | None = None

    def _idle(self) -> None:
        self._close()  # nobody watches: the camera is free

    def _close(self) -> None:
        src, self._source = self._source, None
        if src is not None:
            src.close()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._wait_for_watchers()
                if self._stop.is_set():
                    return
                if self._source is None:
                    try:
                        self._source = self.opener()
                    except Exception as exc:  # no camera, refused settings: shown
                        self.latest.fail(f"{self.name}: {exc}")
                        self._stop.wait(self.retry_s)
                        continue
                try:
                    frame = self._source.read()
                except SourceFailed as exc:
                    self.latest.fail(str(exc))
                    self._close()
                    self._stop.wait(self.retry_s)
                    continue
                if frame is None:
                    self._close()
                elif frame.image is not None:
                    self.latest.put(frame, 0)
        except Exception as exc:  # reported to readers, never lost silently
            self.latest.fail(f"{type(exc).__name__}: {exc}")
        finally:
            self._close()
