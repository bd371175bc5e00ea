"""Exceptions shared by the readers and writers of seamteach's file formats."""

from __future__ import annotations


class FormatError(ValueError):
    """A file does not follow its format (``docs/formats.md``).

    The message always names the file and, where it applies, the field, line or frame
    that is wrong, so an operator can find and fix it.
    """


def check_format_version(value: object, family: str, supported_major: int, where: str) -> None:
    """Refuse a document whose ``format`` key is missing, foreign or of an unknown major.

    ``value`` is the document's ``format`` entry, e.g. ``"seamteach-recording/1"``;
    minor versions (``"/1.2"``) are accepted.
    """
    if not isinstance(value, str) or "/" not in value:
        raise FormatError(f"{where}: 'format' must be a string like '{family}/{supported_major}'")
    name, _, version = value.partition("/")
    if name != family:
        raise FormatError(f"{where}: format is {value!r}, expected '{family}/{supported_major}'")
    major = version.split(".", 1)[0]
    if not major.isdigit():
        raise FormatError(f"{where}: format version {version!r} is not a number")
    if int(major) != supported_major:
        raise FormatError(
            f"{where}: format {value!r} has major version {major}, this reader understands "
            f"only version {supported_major}"
        )
