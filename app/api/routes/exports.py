"""An export's file, streamed from the artifact store by a signed link (app/api/links.py: no
token, as a browser's plain download sends none), answering Range requests so that a broken
download resumes where it stopped."""

from __future__ import annotations

import re
from datetime import UTC, datetime

from fastapi import APIRouter, HTTPException, Query, Request, status
from fastapi.responses import StreamingResponse

from app.api.deps import DbId, SessionDep
from app.api.links import link_error, signed_link
from app.artifacts import artifact_store
from app.db.models import Job

router = APIRouter(prefix="/exports", tags=["datasets"])
MEDIA_TYPES = {"lerobot": "application/zip", "robomimic": "application/x-hdf5"}
RANGE = re.compile(r"bytes=(\d*)-(\d*)")


def export_out(job: Job) -> dict:
    """ExportOut of an export job: its link (fresh each time asked) once it is done."""
    written = (job.metrics or [{}])[-1] if job.status == "done" else {}
    link, expires = signed_link(job.id) if written else (None, None)
    return {"id": job.id, **{k: job.params[k] for k in ("dataset", "version", "format", "split", "video")},
            "status": job.status, "progress": job.progress, "error": job.error,
            "file_name": written.get("file_name"), "bytes": written.get("bytes"), "download": link,
            "download_expires_at": None if expires is None else datetime.fromtimestamp(expires, UTC)}


def _span(header: str | None, size: int) -> tuple[int, int] | None:
    """[start, end) of a single-range `Range: bytes=...` header; None for the whole file (no
    header, or several ranges, which RFC 9110 lets a server answer whole); 416 if unsatisfiable."""
    if header is None or "," in header:
        return None
    match = RANGE.fullmatch(header.strip())
    if match is None or match.groups() == ("", ""):
        return None
    first, last = match.groups()
    start, end = (max(0, size - int(last)), size) if first == "" else (int(first), min(size, int(last) + 1) if last else size)
    if start >= end:
        raise HTTPException(status.HTTP_416_REQUESTED_RANGE_NOT_SATISFIABLE,
                            f"Range: bytes {header!r} are outside the file's {size} bytes",
                            headers={"Content-Range": f"bytes */{size}"})
    return start, end


@router.get("/{export_id}/file", response_class=StreamingResponse, responses={
    200: {"content": {media: {} for media in MEDIA_TYPES.values()}, "description": "the whole file"},
    206: {"content": {media: {} for media in MEDIA_TYPES.values()}, "description": "the range asked for"},
    403: {"description": "a link this server did not make, or an expired one"},
    404: {"description": "no done export of this id"},
    416: {"description": "a range outside the file"}})
def export_file(export_id: DbId, request: Request, session: SessionDep,
                expires: int = Query(ge=0, le=2**40, description="from the export's download link"),
                signature: str = Query(pattern="^[0-9a-f]{64}$", description="from the export's download link")):
    error = link_error(export_id, expires, signature)
    if error is not None:
        raise HTTPException(status.HTTP_403_FORBIDDEN, error)
    job = session.get(Job, export_id)
    if job is None or job.kind != "export" or job.status != "done":
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"export {export_id}: no done export")
    written = job.metrics[-1]  # what the worker stored, its size included (an export never changes)
    size = written["bytes"]
    span = _span(request.headers.get("range"), size)
    start, end = span or (0, size)
    headers = {"Accept-Ranges": "bytes", "Content-Length": str(end - start),
               "Content-Disposition": f'attachment; filename="{written["file_name"]}"'}
    if span is not None:
        headers["Content-Range"] = f"bytes {start}-{end - 1}/{size}"
    return StreamingResponse(artifact_store().stream(written["artifact"], start, end), status_code=206 if span else 200,
                             headers=headers, media_type=MEDIA_TYPES[job.params["format"]])
