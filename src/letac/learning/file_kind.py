"""What kind of file a model path holds, from its first bytes (no torch needed).

Checked before a file is handed to torch, so a user who passes an image, an empty or a cut-short
file as a checkpoint, export or weights file hears what the file is, never torch's internals
(and never advice to load it unsafely).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

__all__ = ["unreadable_reason"]

_MAGIC: tuple[tuple[bytes, str], ...] = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"\x1f\x8b", "a gzip file"),
    (b"\x80", "a pickle, not a torch zip archive"),
)


def unreadable_reason(path: Path) -> str | None:
    """Why ``path`` cannot be a torch file (zip archive) at all, from its bytes; None if it may be.

    Looked at before handing the file to torch, so the user hears what the file is (an image,
    empty, cut short) rather than torch's internals.
    """
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        return f"unreadable: {exc.strerror or exc}"
    if size == 0:
        return "an empty file"
    if zipfile.is_zipfile(path):
        try:
            with zipfile.ZipFile(path) as zf:
                bad = zf.testzip()
        except (zipfile.BadZipFile, OSError, EOFError):
            return "a damaged zip archive"
        return None if bad is None else f"a damaged zip archive ({bad} fails its CRC)"
    if head.startswith(b"PK"):
        return "a truncated or damaged zip archive (cut short while copying?)"
    for magic, what in _MAGIC:
        if head.startswith(magic):
            return what
    return "not a torch file (unrecognised bytes)"
