"""Streaming multipart reception: the file part goes straight to a staged blob, hashed as it
arrives, and the size limit is enforced while streaming (never read whole into memory)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.requests import ClientDisconnect, Request

from service.blobs import BlobStore, StagedBlob
from service.errors import Invalid, PayloadTooLarge, StorageUnavailable, UnsupportedMediaType
from workers.geometry.units import DECLARABLE_UNITS
from workers.geometry.up_axis import UP_AXIS_CHOICES

FILE_FIELD = "file"
MAX_TEXT_FIELD_BYTES = 64 * 1024
# control characters, and the bidirectional overrides, embeddings and isolates that make a
# name show other than it is ("scan\u202egnp.ply" shows as "scanylp.png")
_CONTROL = re.compile("[\x00-\x1f\x7f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


#: The scan upload's ``up_axis`` field (a search's query mesh has none: it is never shown).
UP_AXIS_FIELD: dict[str, Any] = {
    "type": "string",
    "enum": list(UP_AXIS_CHOICES),
    "description": "Which way is up in the file, if known (default auto: glTF's +y, else "
    "estimated from the shape); the pictures are drawn with it up",
}


#: A scan upload's visibility, embargo and rights fields (as `PATCH /scans/{id}` sets them).
ACCESS_FIELDS: dict[str, Any] = {
    "visibility": {
        "type": "string",
        "enum": ["public", "restricted", "private", "inherit"],
        "description": "Who may see the scan; default: as its objects (public without any)",
    },
    "embargo_until": {
        "type": "string",
        "format": "date",
        "description": "Public from this day on (with visibility restricted or private)",
    },
    "licence": {
        "type": "string",
        "description": "A rightsstatements.org or Creative Commons IRI",
    },
    "rights_holder": {"type": "string", "description": "Who holds the rights (needs licence)"},
    "credit_line": {"type": "string", "description": "Credit to print (needs licence)"},
}


def mesh_upload_body(file_description: str, **fields: dict[str, Any]) -> dict[str, Any]:
    """The OpenAPI request body of a multipart mesh upload: the ``file`` part and ``units``,
    plus ``fields``."""
    from workers.geometry.mesh_io import SUPPORTED_FORMATS

    properties: dict[str, Any] = {
        "file": {
            "type": "string",
            "format": "binary",
            "description": f"{file_description}: {', '.join(SUPPORTED_FORMATS)}",
        },
        "units": {
            "type": "string",
            "enum": list(DECLARABLE_UNITS),
            "description": "Length unit of the coordinates, if known",
        },
        **fields,
    }
    schema = {"type": "object", "required": ["file"], "properties": properties}
    return {
        "requestBody": {"required": True, "content": {"multipart/form-data": {"schema": schema}}}
    }


@dataclass
class ReceivedUpload:
    staged: StagedBlob
    filename: str
    fields: dict[str, str] = field(default_factory=dict)


def check_filename(raw: str) -> str:
    """The name to keep; refuses anything that could be read as a path."""
    name = raw.strip()
    if not name:
        raise Invalid("the file part has an empty filename")
    if "/" in name or "\\" in name or name in {".", ".."} or _CONTROL.search(name):
        raise Invalid(
            f"the filename {raw!r} must be a plain file name, without '/', '\\', '..', "
            "control or bidirectional characters"
        )
    if len(name.encode()) > 255:
        raise Invalid("the filename is longer than 255 bytes")
    return name


class _Receiver:
    def __init__(self, store: BlobStore, max_bytes: int) -> None:
        self.store = store
        self.max_bytes = max_bytes
        self.fields: dict[str, str] = {}
        self.staged: StagedBlob | None = None
        self.filename: str | None = None
        self._header_field = b""
        self._header_value = b""
        self._headers: dict[bytes, bytes] = {}
        self._part_name: str | None = None
        self._text: bytearray | None = None

    def callbacks(self) -> dict[str, object]:
        return {
            "on_part_begin": self.part_begin,
            "on_header_field": lambda d, s, e: self._append("_header_field", d[s:e]),
            "on_header_value": lambda d, s, e: self._append("_header_value", d[s:e]),
            "on_header_end": self.header_end,
            "on_headers_finished": self.headers_finished,
            "on_part_data": self.part_data,
            "on_part_end": self.part_end,
        }

    def _append(self, attr: str, data: bytes) -> None:
        setattr(self, attr, getattr(self, attr) + data)

    def part_begin(self) -> None:
        self._headers, self._part_name, self._text = {}, None, None

    def header_end(self) -> None:
        self._headers[self._header_field.lower()] = self._header_value
        self._header_field, self._header_value = b"", b""

    def headers_finished(self) -> None:
        disposition, options = parse_options_header(self._headers.get(b"content-disposition", b""))
        if disposition != b"form-data" or b"name" not in options:
            raise Invalid("each multipart part needs 'Content-Disposition: form-data; name=...'")
        self._part_name = options[b"name"].decode("utf-8", "replace")
        if self._part_name == FILE_FIELD:
            if self.staged is not None:
                raise Invalid("send exactly one 'file' part per upload")
            self.filename = check_filename(options.get(b"filename", b"").decode("utf-8", "replace"))
            self.staged = self.store.stage()
        else:
            self._text = bytearray()

    def part_data(self, data: bytes, start: int, end: int) -> None:
        if self._part_name == FILE_FIELD and self.staged is not None:
            if self.staged.size + (end - start) > self.max_bytes:
                raise PayloadTooLarge(
                    f"the file is larger than the limit of {self.max_bytes} bytes",
                    limit_bytes=self.max_bytes,
                )
            self.staged.write(memoryview(data)[start:end])
        elif self._text is not None:
            self._text += data[start:end]
            if len(self._text) > MAX_TEXT_FIELD_BYTES:
                raise Invalid(
                    f"form field {self._part_name!r} is longer than {MAX_TEXT_FIELD_BYTES} bytes"
                )

    def part_end(self) -> None:
        if self._text is not None and self._part_name is not None:
            self.fields[self._part_name] = self._text.decode("utf-8", "replace")
        self._text = None

    def discard(self) -> None:
        if self.staged is not None:
            self.staged.discard()


async def receive_upload(request: Request, store: BlobStore, max_bytes: int) -> ReceivedUpload:
    """Read a ``multipart/form-data`` body with one ``file`` part (and optional text fields)."""
    content_type, options = parse_options_header(request.headers.get("content-type"))
    if content_type != b"multipart/form-data" or b"boundary" not in options:
        raise UnsupportedMediaType("upload the scan as multipart/form-data with a 'file' part")
    declared = request.headers.get("content-length")
    if declared and declared.isdigit() and int(declared) > max_bytes + MAX_TEXT_FIELD_BYTES:
        raise PayloadTooLarge(
            f"the upload is larger than the limit of {max_bytes} bytes", limit_bytes=max_bytes
        )
    receiver = _Receiver(store, max_bytes)
    parser = MultipartParser(options[b"boundary"], receiver.callbacks())  # type: ignore[arg-type]
    try:
        async for chunk in request.stream():
            parser.write(chunk)
        parser.finalize()
    except ClientDisconnect:
        receiver.discard()
        raise Invalid("the client closed the connection before the upload finished") from None
    except (Invalid, PayloadTooLarge):
        receiver.discard()
        raise
    except OSError as exc:  # the blob store's disk: full, read-only, not ours
        receiver.discard()
        raise StorageUnavailable.of(exc) from None
    except Exception as exc:  # the multipart parser's own errors
        receiver.discard()
        raise Invalid(f"the multipart body could not be parsed: {exc}") from None
    if receiver.staged is None or receiver.filename is None:
        raise Invalid("the upload has no 'file' part")
    receiver.staged.close()
    return ReceivedUpload(receiver.staged, receiver.filename, receiver.fields)
