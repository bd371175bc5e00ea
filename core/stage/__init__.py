"""Stages a teaching session steers: over OPC UA (:mod:`.opcua`, the PLC of a real cell or
the simulated one of :mod:`core.sim.plc`), with the application certificates it needs
(:mod:`.pki`)."""
