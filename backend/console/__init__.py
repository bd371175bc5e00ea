"""The console's two doors into the server: the bridge it acts through (bridge.py) and
the relay browsers reach it by (relay.py)."""
