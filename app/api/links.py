"""Short-lived download links. A plain link cannot send the token in a header, so a done
export's link carries its expiry and an HMAC-SHA256 of (export id, expiry) under the link
secret (settings.link_secret, or one drawn when the process starts)."""

from __future__ import annotations

import hashlib
import hmac
import secrets
import time

from app.settings import get_settings

LINK_TTL_S = 900
_DRAWN = secrets.token_bytes(32)


def _signature(export_id: int, expires: int) -> str:
    key = get_settings().link_secret.encode() or _DRAWN
    return hmac.new(key, f"{export_id}.{expires}".encode(), hashlib.sha256).hexdigest()


def signed_link(export_id: int) -> tuple[str, int]:
    """(path, expiry as a UNIX time) of the export's file, good for LINK_TTL_S."""
    expires = int(time.time()) + LINK_TTL_S
    return f"/api/exports/{export_id}/file?expires={expires}&signature={_signature(export_id, expires)}", expires


def link_error(export_id: int, expires: int, signature: str) -> str | None:
    """Why the link does not open the export's file (naming the field), or None."""
    if not hmac.compare_digest(signature.encode(), _signature(export_id, expires).encode()):
        return "signature: not a link this server made for this export"
    if expires < time.time():
        return "expires: the link has expired; ask for the export again for a new one"
    return None
