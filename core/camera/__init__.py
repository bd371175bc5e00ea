"""Cameras as frame sources: the frame handling every camera shares, its SDKs (Basler
pylon, GenICam through harvesters), and the emulation hook for pylon's camera emulation."""
