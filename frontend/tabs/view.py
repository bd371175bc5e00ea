"""*View*: the scene's layers (shared: every browser sees a switch), fit to the work and
the view presets (this browser's camera)."""

from __future__ import annotations

from collections.abc import Callable

import viser

from frontend.fields import set_value
from frontend.scene import LAYERS
from frontend.tabhost import TabHost


class ViewTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, guard, host = panel.gui, panel.guard, panel.host
        gui.add_markdown("Layers (the scene is shared: every browser sees the switch)")
        self.layers = {key: gui.add_checkbox(title, panel.scene.layers[key])
                       for key, title in LAYERS.items()}
        for key, box in self.layers.items():
            box.on_update(guard(self._switch(key)))
        self.fit = gui.add_button("Fit to work", icon=viser.Icon.ZOOM_IN)
        self.fit.on_click(guard(lambda e: host.view(e.client, "fit")))
        self.views = gui.add_button_group("View", ("top", "side", "torch"))
        self.views.on_click(guard(lambda e: host.view(e.client, self.views.value)))

    def _switch(self, key: str) -> Callable[[viser.GuiEvent], None]:
        def switch(_: viser.GuiEvent) -> None:
            self.panel.host.layer_changed(key, bool(self.layers[key].value))
        return switch

    def show_layer(self, key: str, visible: bool) -> None:
        set_value(self.layers[key], visible)  # (a server-side set: the guard ignores it)
