"""The server's teaching engine: the service (one session at a time), the sources a
start request opens, the spare sensor process."""
