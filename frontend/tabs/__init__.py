"""The control column's tabs, one module each: its widgets created with their callbacks
beside them, as viser's examples write them. A tab gets the panel (:class:`frontend.panel.
Panel`) for what every tab shares: the server's actions, the scene, the guard that runs a
callback for a logged-in client only, notifications and questions."""

#: a dropdown's only option when there is nothing to choose
NONE = "(none)"
