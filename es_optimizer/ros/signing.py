"""Optional message authentication with a shared secret (an HMAC), since the ROS 2 wheels this
project installs carry no DDS-Security.

Without a secret anyone on the domain may hand out work or send results; leases stop a node
that was not given one (es_optimizer.dispatch.leases), but a node can still ask for a lease of its
own and lie about it. With a secret, the optimizer signs each Generation and each work offer,
evaluators sign their results and heartbeats, and both sides of ~/evaluate sign: a node that
lacks the secret can neither feed results nor hand out work, and what it sends is dropped
with a logged reason.

The secret reaches every node out of band, through the environment: ``ES_ROS2_SECRET_FILE``
(a file whose bytes, stripped of surrounding whitespace, are the key) or ``ES_ROS2_SECRET``
(the key itself). It is off when neither is set, which suits one machine or a trusted network.

What is signed is a canonical encoding of every field but ``signature`` (:func:`canonical`),
not the message's CDR bytes: rmw leaves CDR alignment padding uninitialised, so the same
message serialises to different bytes from one call to the next. A response also covers the
nonce of its request, so it cannot be replayed to another request.
"""

from __future__ import annotations

import array
import hashlib
import hmac
import os
import secrets
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

SECRET_ENV, SECRET_FILE_ENV = "ES_ROS2_SECRET", "ES_ROS2_SECRET_FILE"
MIN_SECRET_BYTES = 16


class SecretError(ValueError):
    """The configured secret cannot be used (the message says why)."""


def load_secret(environ: dict[str, str] | None = None) -> bytes | None:
    """The shared secret the environment names, or None when authentication is off."""
    env = os.environ if environ is None else environ
    path, value = env.get(SECRET_FILE_ENV, ""), env.get(SECRET_ENV, "")
    if path and value:
        raise SecretError(f"set {SECRET_FILE_ENV} or {SECRET_ENV}, not both")
    if path:
        try:
            key = Path(path).read_bytes().strip()
        except OSError as err:
            raise SecretError(f"{SECRET_FILE_ENV}={path}: {err.strerror}") from err
    elif value:
        key = value.encode()
    else:
        return None
    if len(key) < MIN_SECRET_BYTES:
        raise SecretError(f"the shared secret has {len(key)} bytes; use at least "
                          f"{MIN_SECRET_BYTES} (e.g. `openssl rand -hex 32 > es.key`)")
    return key


def canonical(value: Any, skip: str = "") -> Iterator[bytes]:
    """Unambiguous bytes of a ROS message value (every length and type is written), field
    by field in definition order, leaving out the top-level field named ``skip``."""
    if hasattr(value, "get_fields_and_field_types"):
        for name in value.get_fields_and_field_types():
            if name != skip:
                yield name.encode() + b"="
                yield from canonical(getattr(value, name))
    elif isinstance(value, array.array):
        yield b"a" + value.typecode.encode() + struct.pack("<q", len(value)) + value.tobytes()
    elif isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value)
        yield b"n" + data.dtype.str.encode() + struct.pack("<q", data.size) + data.tobytes()
    elif isinstance(value, (bytes, bytearray)):
        yield b"b" + struct.pack("<q", len(value)) + bytes(value)
    elif isinstance(value, str):
        data = value.encode()
        yield b"s" + struct.pack("<q", len(data)) + data
    elif isinstance(value, bool):
        yield b"t" if value else b"f"
    elif isinstance(value, int):
        yield b"i" + value.to_bytes(9, "little", signed=True)
    elif isinstance(value, float):
        yield b"d" + struct.pack("<d", value)
    elif isinstance(value, (list, tuple)):
        yield b"l" + struct.pack("<q", len(value))
        for item in value:
            yield from canonical(item)
    else:
        raise TypeError(f"cannot sign a field of type {type(value).__name__}")


def new_nonce() -> int:
    return secrets.randbits(63)


class Signer:
    """Signs and checks es messages under one secret; with none, signs nothing and accepts all."""

    def __init__(self, secret: bytes | None) -> None:
        self.secret = secret

    @classmethod
    def from_environment(cls) -> Signer:
        return cls(load_secret())

    @property
    def enabled(self) -> bool:
        return self.secret is not None

    def _digest(self, msg: Any, nonce: int) -> bytes:
        mac = hmac.new(self.secret, type(msg).__name__.encode() + nonce.to_bytes(8, "little"),
                       hashlib.sha256)
        for part in canonical(msg, skip="signature"):
            mac.update(part)
        return mac.digest()

    def sign(self, msg: Any, nonce: int = 0) -> Any:
        """Set ``msg.signature`` (a response: with its request's ``nonce``); returns ``msg``."""
        if self.secret is not None:
            msg.signature = self._digest(msg, nonce)
        return msg

    def check(self, msg: Any, nonce: int = 0) -> str:
        """Why ``msg`` is not authentic, or "" when it is (always, without a secret)."""
        if self.secret is None:
            return ""
        signature = bytes(msg.signature)
        if not signature:
            return "it is not signed (this domain requires the shared secret)"
        if not hmac.compare_digest(signature, self._digest(msg, nonce)):
            return "its signature does not match the shared secret"
        return ""
