"""seamteach as an OPC UA server for the cell's PLC: the job state machine
(:mod:`backend.plc.job`) and its address space (:mod:`backend.plc.server`)."""
