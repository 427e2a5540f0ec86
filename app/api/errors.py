"""One error shape for every refusal, documented on every operation that can give it.

FastAPI answers a request it cannot parse with `detail` as a list of {loc, msg, type} and
our routes refuse with `detail` as a sentence; clients (and the OpenAPI schema) get one shape
instead: `{"detail": "field: what is allowed; ...", "errors": [...]}`, `errors` present only
for a request that failed validation. The schema names, per operation, the codes it can
return: 422 for any with parameters or a body, and 401, 403, 404 and 409 for those that need
a token (a role, a resource that may not exist, a state that may conflict)."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

from app.api.schemas import Error

AUTH_CODES = {401: "no valid token", 403: "the role may not do this", 404: "no such resource",
              409: "conflicts with the stored state"}


def describe(errors: list[dict]) -> str:
    """'field: message; ...' (the location without its 'query'/'path'/'body' prefix)."""
    parts = []
    for error in errors:
        loc = [str(p) for p in error.get("loc", ())][1:]
        parts.append(f"{'.'.join(loc) or 'request'}: {error.get('msg', 'invalid')}")
    return "; ".join(parts)


async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = jsonable_encoder(exc.errors(), custom_encoder={Exception: str})
    for error in errors:
        error.pop("ctx", None)  # may hold the raw exception; msg already says it
        error.pop("input", None)  # echoes what was sent, possibly huge
    return JSONResponse({"detail": describe(errors), "errors": errors}, status_code=422)


def _path_patterns(app: FastAPI) -> list[tuple]:
    """(compiled path, its parameter count, its methods) of every OpenAPI path, built once."""
    if not hasattr(app.state, "path_patterns"):
        app.state.path_patterns = [(compile_path(template)[0], template.count("{"), {m.upper() for m in operations})
                                   for template, operations in app.openapi()["paths"].items()]
    return app.state.path_patterns


async def method_not_allowed(request: Request, exc: StarletteHTTPException) -> JSONResponse:
    """405 with every method the path has in Allow (RFC 9110), not only those of the first
    route that matched it (GET and POST of /api/jobs are two routes)."""
    path = request.url.path
    matches = [(params, methods) for pattern, params, methods in _path_patterns(request.app) if pattern.match(path)]
    # /datasets/preview is its own resource, not /datasets/{name}: the fewest parameters win,
    # as the router's order of routes has it
    fewest = min((params for params, _ in matches), default=0)
    methods = sorted({method for params, found in matches if params == fewest for method in found})
    allow = ", ".join(methods)
    return JSONResponse({"detail": f"method {request.method}: not allowed here; allowed: {allow}"},
                        status_code=405, headers={"Allow": allow})


def install(app: FastAPI) -> None:
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(405, method_not_allowed)

    def openapi() -> dict:
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(title=app.title, version=app.version, routes=app.routes)
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        components["Error"] = Error.model_json_schema(ref_template="#/components/schemas/{model}")
        components.pop("HTTPValidationError", None)
        components.pop("ValidationError", None)
        error = {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}}
        for operations in schema["paths"].values():
            for operation in operations.values():
                codes = dict(AUTH_CODES) if "security" in operation else {}  # the bearer token's routes
                if "parameters" in operation or "requestBody" in operation:
                    codes[422] = "the request is invalid"
                if "requestBody" in operation:
                    codes[400] = "the body is not JSON"
                responses = operation.setdefault("responses", {})
                for code, why in codes.items():
                    responses[str(code)] = {"description": why, **error}
        app.openapi_schema = schema
        return schema

    app.openapi = openapi
