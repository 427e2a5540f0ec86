from fastapi import APIRouter, HTTPException, Response, status

from app.api.deps import AdminUser, CurrentUser, PageDep, SessionDep, UserName
from app.api.schemas import UserCreate, UserCreated, UserOut, UserToken
from app.auth import add_user, revoke_token, rotate_token
from app.db.models import User
from app.db.queries import get_user, list_users

router = APIRouter(prefix="/users", tags=["users"])


@router.get("/me", response_model=UserOut)
def me(user: CurrentUser) -> User:
    return user


@router.get("", response_model=list[UserOut])
def users(session: SessionDep, _: AdminUser, page: PageDep, response: Response) -> list[User]:
    return page.of(response, list_users(session))


@router.post("", response_model=UserCreated, status_code=status.HTTP_201_CREATED)
def create_user(body: UserCreate, session: SessionDep, admin: AdminUser) -> UserCreated:
    try:
        token = add_user(session, body.name, body.role, by=admin)
    except ValueError as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from None
    session.commit()
    user = get_user(session, body.name)
    return UserCreated(**UserOut.model_validate(user).model_dump(), token=token)


def _refuse(error: Exception) -> HTTPException:
    code = status.HTTP_404_NOT_FOUND if isinstance(error, LookupError) else status.HTTP_409_CONFLICT
    return HTTPException(code, str(error).strip("'\""))


@router.post("/{name}/token", response_model=UserToken)
def rotate(name: UserName, session: SessionDep, admin: AdminUser) -> UserToken:
    """A new token for the user, shown only now; their old one is refused from now on,
    in open cockpit tabs too."""
    try:
        token = rotate_token(session, name, by=admin)
    except (LookupError, ValueError) as error:
        raise _refuse(error) from None
    session.commit()
    return UserToken(name=name, token=token)


@router.delete("/{name}/token", status_code=status.HTTP_204_NO_CONTENT)
def revoke(name: UserName, session: SessionDep, admin: AdminUser) -> None:
    """Revoke the user's token: they are disabled until an admin rotates in a new one."""
    if name == admin.name:
        raise HTTPException(status.HTTP_409_CONFLICT, "name: you would lock yourself out; rotate your token instead")
    try:
        revoke_token(session, name, by=admin)
    except (LookupError, ValueError) as error:
        raise _refuse(error) from None
    session.commit()
