"""Users' tokens: made once, shown once, stored hashed.

Tokens are 192 random bits, so a plain SHA-256 of them cannot be brute-forced; a slow password
hash would only slow every request down.
"""

from __future__ import annotations

import hashlib
import os
import secrets
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db import audit
from app.db.engine import private_dir
from app.db.models import ROLES, SYSTEM_ACCOUNTS, User

ADMIN_NAME = "admin"
ADMIN_TOKEN_FILE = "admin-token"


def new_token() -> str:
    return secrets.token_urlsafe(24)


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def add_user(session: Session, name: str, role: str, by: User | None = None) -> str:
    """Create a user and return their token (the only time it exists in clear); audited as
    `by`'s (None: the command line, or the first start's admin)."""
    if role not in ROLES:
        raise ValueError(f"role: expected one of {', '.join(ROLES)}, got {role!r}")
    if not name or len(name) > 64 or not name.replace("-", "").replace("_", "").replace(".", "").isalnum():
        raise ValueError(f"name: expected 1..64 letters, digits, '-', '_' or '.', got {name!r}")
    if name in SYSTEM_ACCOUNTS:
        raise ValueError(f"name: {name!r} is reserved for the system's own account ({', '.join(SYSTEM_ACCOUNTS)})")
    if session.scalar(select(User).where(User.name == name)) is not None:
        raise ValueError(f"name: a user called {name!r} already exists")
    token = new_token()
    session.add(User(name=name, role=role, token_hash=hash_token(token)))
    session.flush()
    audit.record(session, by, "user_created", name, role=role)
    return token


def _person(session: Session, name: str) -> User:
    user = session.scalar(select(User).where(User.name == name))
    if user is None:
        raise LookupError(f"user {name!r}: not found")
    if user.system:
        raise ValueError(f"name: {name!r} is the system's own account; it has no token")
    return user


def rotate_token(session: Session, name: str, by: User | None = None) -> str:
    """A new token for `name`, returned once; the old one is refused from the next request on."""
    user, token = _person(session, name), new_token()
    user.token_hash = hash_token(token)
    session.flush()
    audit.record(session, by, "token_rotated", name)
    return token


def revoke_token(session: Session, name: str, by: User | None = None) -> None:
    """No token of `name`'s works any more (the user is disabled) until one is rotated in."""
    _person(session, name).token_hash = None
    session.flush()
    audit.record(session, by, "token_revoked", name)


def authenticate(session: Session, token: str | None) -> User | None:
    if not token:
        return None
    return session.scalar(select(User).where(User.token_hash == hash_token(token)))


def ensure_admin(session: Session, data_dir: Path) -> str | None:
    """On a first start (no admin yet), create `admin`, write its token to
    data_dir/admin-token (mode 0600; removed at the token's first use) and return it;
    otherwise None."""
    if session.scalar(select(User).where(User.role == "admin")) is not None:
        return None
    token = add_user(session, ADMIN_NAME, "admin")
    path = private_dir(data_dir) / ADMIN_TOKEN_FILE
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(token + "\n")
    os.chmod(path, 0o600)
    return token


def forget_admin_token_file(data_dir: Path, token: str) -> None:
    """The first-start token file has done its job once that token is used: remove it, so the
    token lives only where the admin put it."""
    path = data_dir / ADMIN_TOKEN_FILE
    try:
        if path.read_text().strip() == token:
            path.unlink()
    except OSError:  # gone already (or unreadable: then the admin removes it)
        pass
