"""Typed dependencies for the routes: a DB session, the current user, role checks, a page."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Callable, Iterator

from fastapi import Depends, HTTPException, Path, Query, Request, Response, status
from pydantic import Field
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from app.auth import authenticate, forget_admin_token_file
from app.api.schemas import DATASET_NAME, MAX_ID, USER_NAME
from app.db.models import User
from app.settings import get_settings

bearer = HTTPBearer(auto_error=False)

# Row ids are 32-bit integers in the store: anything larger is refused as invalid (422)
# rather than sent to the database to overflow.
DbId = Annotated[int, Path(ge=1, le=MAX_ID, description="a row id")]
QueryId = Annotated[int, Field(ge=1, le=MAX_ID)]
# Names in paths, checked as the store allows them (schemas.USER_NAME, DATASET_NAME).
UserName = Annotated[str, Path(pattern=USER_NAME, max_length=64, description="a user's name")]
DatasetName = Annotated[str, Path(pattern=DATASET_NAME, max_length=128, description="a dataset's name")]
# A labeling queue item's opaque key (app.db.label_queue): what labelers know episodes by.
LABEL_KEY = r"^[A-Za-z0-9_-]{1,32}$"
LabelKey = Annotated[str, Path(pattern=LABEL_KEY, description="a labeling queue item's key")]
QueryLabelKey = Annotated[str, Field(pattern=LABEL_KEY)]


def get_db(request: Request) -> Iterator[Session]:
    with request.app.state.sessions() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_db)]


def get_current_user(session: SessionDep,
                     credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]) -> User:
    user = authenticate(session, credentials.credentials if credentials else None)
    if user is None:
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "a valid token is required: Authorization: Bearer <token>",
                            headers={"WWW-Authenticate": "Bearer"})
    if user.role == "admin":
        forget_admin_token_file(get_settings().data_dir, credentials.credentials)
    return user


CurrentUser = Annotated[User, Depends(get_current_user)]


def require_role(*roles: str) -> Callable[[User], User]:
    """A dependency that lets through only users with one of `roles` (admins always)."""
    def check(user: CurrentUser) -> User:
        if user.role != "admin" and user.role not in roles:
            raise HTTPException(status.HTTP_403_FORBIDDEN, f"role {user.role!r} may not do this; needs one of "
                                                           f"{', '.join(('admin',) + roles)}")
        return user
    return check


# The roles that see how episodes were made (protocols, operators, jobs, A/B arms).
READERS = ("researcher", "admin")
AdminUser = Annotated[User, Depends(require_role())]
ResearcherUser = Annotated[User, Depends(require_role("researcher"))]


@dataclass(frozen=True)
class Page:
    """`limit` and `offset` of a list endpoint; the response's X-Total-Count says how many match."""
    limit: int
    offset: int

    def of(self, response: Response, items: list) -> list:
        """This page of `items` (a list small enough to count whole: users, datasets, checkpoints)."""
        response.headers["X-Total-Count"] = str(len(items))
        return items[self.offset:self.offset + self.limit]


def page(limit: int = Query(1000, ge=1, le=1000, description="items per page"),
         offset: int = Query(0, ge=0, le=MAX_ID, description="items to skip")) -> Page:
    return Page(limit, offset)


PageDep = Annotated[Page, Depends(page)]
