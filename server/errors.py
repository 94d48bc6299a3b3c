"""One error shape for every 4xx: ``{"detail": "<one string naming the field, file or line>"}``.

FastAPI's default validation answer (a list of objects) is replaced, and the OpenAPI document
is patched to say so.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from mapping.errors import SemmapError


class ErrorDetail(BaseModel):
    """Every error answer."""

    detail: str


def dotted(loc: tuple[Any, ...] | list[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def validation_message(exc: RequestValidationError | ValidationError) -> str:
    err = exc.errors()[0]
    loc = list(err.get("loc", ()))
    # "body.events[0]" names the field as the client wrote it: "events[0]".
    if loc and loc[0] in ("body", "query", "path", "header", "cookie") and len(loc) > 1:
        loc = loc[1:]
    field = dotted(loc)
    msg = "missing" if err.get("type") == "missing" else str(err.get("msg", "invalid"))
    msg = msg.removeprefix("Value error, ")
    more = len(exc.errors()) - 1
    suffix = f" (and {more} more error{'s' if more > 1 else ''})" if more else ""
    return f"{field}: {msg}{suffix}" if field else msg + suffix


def install(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": validation_message(exc)}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        return JSONResponse({"detail": detail}, status_code=exc.status_code, headers=getattr(exc, "headers", None))

    @app.exception_handler(SemmapError)
    async def _semmap(request: Request, exc: SemmapError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    original = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = original()
        comps = schema.setdefault("components", {}).setdefault("schemas", {})
        comps["ErrorDetail"] = ErrorDetail.model_json_schema()
        comps.pop("HTTPValidationError", None)
        comps.pop("ValidationError", None)
        ref = {"$ref": "#/components/schemas/ErrorDetail"}
        for methods in schema.get("paths", {}).values():
            for op in methods.values():
                responses = op.get("responses", {})
                if "422" in responses:
                    responses["422"] = {
                        "description": "Validation error: one string naming the field",
                        "content": {"application/json": {"schema": ref}},
                    }
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
