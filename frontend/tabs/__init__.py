"""The control column's tabs, one module each: its widgets created with their callbacks
beside them, as viser's examples write them. A tab gets its panel as a
:class:`frontend.tabhost.TabHost` — what every tab shares: the server's actions, the scene,
the selected path, the export's choice, the guard that runs a callback for a logged-in
client only, notifications and questions — and never imports the panel or another tab."""

#: a dropdown's only option when there is nothing to choose
NONE = "(none)"
