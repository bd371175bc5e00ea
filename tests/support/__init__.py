"""Helpers the tests share (one place: servers, clients, waits)."""
