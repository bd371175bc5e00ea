"""The one error calibration raises: bad or insufficient input, with a message that
names the files concerned."""


class CalibrationError(ValueError):
    """The input cannot give a calibration (unreadable images, no board, too few or
    degenerate views…); the message says which files and why."""
