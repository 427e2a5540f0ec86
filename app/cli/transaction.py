"""One store write for a command: `change(session)` in a transaction, and a refusal turned into
an exit that names the field and why (the model and service layers raise ValueError or
LookupError with that text)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from sqlalchemy.orm import Session

from app.db.migrate import open_store

T = TypeVar("T")


def in_one_transaction(command: str, change: Callable[[Session], T]) -> T:
    try:
        with open_store().begin() as session:
            return change(session)
    except (LookupError, ValueError) as error:  # LookupError's text comes quoted
        raise SystemExit(f"{command}: {str(error).strip(chr(39))}") from None
