"""What a tab asks of the panel it sits in: the panel implements :class:`TabHost`, and a
tab depends on this protocol only (never on the panel, never on another tab): the selected
path, the saved paths, the export's choice, notifications, questions and the guard."""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from typing import Any, Literal, Protocol

import viser

from frontend.actions import ConsoleActions, SavedPath
from frontend.scene import SceneView

#: a button's colour (viser's choices)
Colour = Literal["dark", "gray", "red", "pink", "grape", "violet", "indigo", "blue", "cyan",
                 "green", "lime", "yellow", "orange", "teal"]


class PanelHost(Protocol):
    """What a panel asks of the console that owns every panel."""

    def paths_changed(self) -> None:
        """Saved paths changed here: every panel re-reads them."""

    def layer_changed(self, layer: str, visible: bool) -> None:
        """A scene layer switched here: the shared scene and every panel follow."""

    def view(self, client: Any, preset: str, bounds: Any = None) -> None:
        """Move this client's camera to a view preset (of ``bounds``: a world box, mm)."""


class TabHost(Protocol):
    """What every tab may use of its panel."""

    gui: viser.GuiApi
    client: Any
    actions: ConsoleActions
    scene: SceneView
    lock: threading.RLock
    host: PanelHost
    #: the line above the tabs (markdown) and the scene's colour legend (html)
    headline: Any
    legend: Any
    #: the operator changed the source after a session ended: show the idle sensor
    released: bool

    def guard(self, fn: Callable[[viser.GuiEvent], None]) -> Callable[[viser.GuiEvent], None]:
        """``fn`` as a widget's callback (refused for a client not logged in, a disabled
        control; a failure becomes a notification)."""
        ...

    def notify(self, client: Any, title: str, body: str, error: bool = False) -> None: ...

    def set_text(self, handle: Any, key: str, content: str, urgent: bool = False) -> None:
        """A markdown's content, sent only when it changed (rate-limited unless
        ``urgent``)."""
        ...

    def ask(self, title: str, text: str, choices: list[tuple[str, Colour | None,
                                                             Callable[[Any], None]]]
            ) -> None:
        """A modal question: one button per choice and Cancel."""
        ...

    def selected_path(self) -> SavedPath:
        """The saved path chosen in *Paths* (ValueError when there is none)."""
        ...

    def saved_paths(self) -> Mapping[str, SavedPath]:
        """Every saved path by its label in the dropdowns."""
        ...

    def export_choice(self) -> tuple[str, dict[str, Any]]:
        """The *Export* tab's format (its key) and options, as the export takes them."""
        ...
