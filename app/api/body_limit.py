"""Request bodies are bounded before anything reads them.

FastAPI reads a whole body before its route's dependencies (the token check among them) run,
so without a bound one unauthenticated POST can make the server hold any amount of memory.
This ASGI middleware answers 413 to a body over the limit: at once when its Content-Length
says so (nothing of it is read), else as soon as the chunks received pass it."""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Message, Receive, Scope, Send


class TooLarge(Exception):
    pass


class BodyLimit:
    def __init__(self, app: ASGIApp, max_bytes: int):
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = dict(scope["headers"]).get(b"content-length")
        if length is not None and (not length.isdigit() or int(length) > self.max_bytes):
            return await self._refuse(send)
        received, over, refused = 0, False, False

        async def bounded_receive() -> Message:
            nonlocal received, over
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    over = True
                    raise TooLarge
            return message

        async def replacing_send(message: Message) -> None:
            # The route may have turned TooLarge into an error of its own (FastAPI answers 400
            # to a body it could not read): whatever it answers, the client gets the 413.
            nonlocal refused
            if not over:
                await send(message)
            elif message["type"] == "http.response.start":
                refused = True
                await self._refuse(send)

        try:
            await self.app(scope, bounded_receive, replacing_send)
        except TooLarge:
            if not refused:
                await self._refuse(send)

    async def _refuse(self, send: Send) -> None:
        body = json.dumps({"detail": f"request body: larger than {self.max_bytes} bytes (VBT_MAX_BODY_BYTES)"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})
