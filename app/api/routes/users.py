from fastapi import APIRouter, HTTPException, status

from app.api.deps import AdminUser, CurrentUser, SessionDep
from app.api.schemas import UserCreate, UserCreated, UserOut
from app.auth import add_user
from app.db.models import User
from app.db.queries import get_user, list_users

router = APIRouter(prefix="/users", tags=["users"])


@router.get("/me", response_model=UserOut)
def me(user: CurrentUser) -> User:
    return user


@router.get("", response_model=list[UserOut])
def users(session: SessionDep, _: AdminUser) -> list[User]:
    return list_users(session)


@router.post("", response_model=UserCreated, status_code=status.HTTP_201_CREATED)
def create_user(body: UserCreate, session: SessionDep, _: AdminUser) -> UserCreated:
    try:
        token = add_user(session, body.name, body.role)
    except ValueError as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from None
    session.commit()
    user = get_user(session, body.name)
    return UserCreated(**UserOut.model_validate(user).model_dump(), token=token)
