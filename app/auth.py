"""Who a request is from, checked once: the API keys and the owner of what a request creates.

The one security check of the service is ``api_key``, a FastAPI security dependency declared
on every /v1 router and on /metrics (``AUTH``). FastAPI runs it on the routes it serves, and
``routes.common.LeanRoute`` runs a route's dependencies itself before it reads the body, so a
request without the key is a 401 whatever its body.

Keys:

- none configured: no key is needed; a request is its client (``X-Client-ID``, else the
  address);
- ``BILATUNE_API_KEY``: one key shared by every client; ownership is still by client;
- ``BILATUNE_API_KEYS``: a file of named keys, one ``name:key`` or ``name:key:admin`` a line
  (``#`` starts a comment, blank lines are skipped). Each name is a person (or a script's
  account): what a request with that key creates is that name's, whatever machine it came
  from; an ``admin`` key sees everything. Both may be set: the shared key then counts as a
  client identity, never as a name.

Only ``Authorization: Bearer <key>`` opens the service (that exact scheme and one space).
"""

from __future__ import annotations

import hashlib
import re
import secrets
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from pathlib import Path

from fastapi import Request, Security
from fastapi.security import HTTPBearer

from .errors import ApiError

__all__ = [
    "AUTH",
    "KeyFileError",
    "KeyRing",
    "Principal",
    "api_key",
    "client_of",
    "load_keys",
    "principal",
]

#: A key's name: what it owns is stored under it.
_NAME = re.compile(r"^[A-Za-z0-9._-]{1,64}$")
#: A key: printable, no spaces nor colons (the file's separator).
_KEY = re.compile(r"^[!-9;-~]{16,256}$")
_UNAUTHORIZED = "This service requires 'Authorization: Bearer <key>'."


@dataclass(frozen=True)
class Principal:
    """Who sent a request.

    Attributes
    ----------
    owner : str
        What the request creates belongs to this: ``key:<name>`` for a named key, else
        ``client:<X-Client-ID or address>``.
    admin : bool
        Whether it may see and remove everything.
    """

    owner: str
    admin: bool = False

    def owns(self, owner: str) -> bool:
        """Whether a resource of ``owner`` is this principal's to see or remove."""
        return self.admin or secrets.compare_digest(owner.encode(), self.owner.encode())


class KeyFileError(ValueError):
    """A ``BILATUNE_API_KEYS`` file that cannot be used; the message names the line."""


def _digest(key: bytes) -> bytes:
    return hashlib.sha256(key).digest()


@dataclass(frozen=True)
class _Named:
    name: str
    admin: bool


def load_keys(path: Path) -> dict[bytes, _Named]:
    """The named keys of a keys file, by the SHA-256 digest of each key.

    Raises
    ------
    KeyFileError
        A line is not ``name:key[:admin]``, a name or key is repeated, or a key is shorter
        than 16 characters.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise KeyFileError(f"API keys file {str(path)!r}: cannot be read ({e})") from None
    out: dict[bytes, _Named] = {}
    names: set[str] = set()
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split(":")
        where = f"API keys file {str(path)!r}, line {n}"
        if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "admin"):
            raise KeyFileError(f"{where}: expected 'name:key' or 'name:key:admin'")
        name, key = parts[0], parts[1]
        if not _NAME.match(name):
            raise KeyFileError(f"{where}: a name is 1-64 letters, digits, '.', '_' or '-'")
        if not _KEY.match(key):
            raise KeyFileError(f"{where}: a key is 16-256 printable characters, no ':'")
        if name in names:
            raise KeyFileError(f"{where}: the name {name!r} is given twice")
        digest = _digest(key.encode())
        if digest in out:
            raise KeyFileError(f"{where}: this key is given twice")
        names.add(name)
        out[digest] = _Named(name, len(parts) == 3)
    if not out:
        raise KeyFileError(f"API keys file {str(path)!r}: no key in it")
    return out


class KeyRing:
    """The keys a deployment accepts (none: the service is open).

    Parameters
    ----------
    shared : str, optional
        The key shared by every client (``BILATUNE_API_KEY``).
    named : mapping, optional
        Named keys by digest (``load_keys``).
    """

    def __init__(
        self, shared: str | None = None, named: Mapping[bytes, _Named] | None = None
    ) -> None:
        self._shared = None if shared is None else _digest(shared.encode())
        self._named = dict(named or {})

    def describe(self) -> str:
        """What the keys are, for the log (never a key)."""
        if not self.required:
            return "none (open)"
        parts = ["a shared key"] if self._shared is not None else []
        if self._named:
            admins = sum(n.admin for n in self._named.values())
            parts.append(f"{len(self._named)} named ({admins} admin)")
        return ", ".join(parts)

    @property
    def required(self) -> bool:
        """Whether a request needs a key."""
        return self._shared is not None or bool(self._named)

    def check(self, header: bytes | None, client: Hashable) -> Principal:
        """The principal of a request whose Authorization header is ``header``.

        Raises
        ------
        ApiError
            401 when a key is required and ``header`` is not exactly ``Bearer <a key>``.
        """
        as_client = Principal(f"client:{client}")
        if not self.required:
            return as_client
        if header is None or not header.startswith(b"Bearer ") or len(header) < 8:
            raise _unauthorized()
        digest = _digest(header[7:])
        named = self._named.get(digest)
        if named is not None:
            return Principal(f"key:{named.name}", named.admin)
        if self._shared is not None and secrets.compare_digest(digest, self._shared):
            return as_client
        raise _unauthorized()


def _unauthorized() -> ApiError:
    return ApiError(
        401, "unauthorized", _UNAUTHORIZED, headers={"WWW-Authenticate": 'Bearer realm="bilatune"'}
    )


def client_of(request: Request) -> str:
    """Who a request is from without a key: ``X-Client-ID`` (64 characters at most) or the
    client's address. Also the round-robin identity among clients."""
    return _client(request.scope, request.headers.get("x-client-id"))


def _client(scope: Mapping[str, object], given: str | bytes | None) -> str:
    if given:
        text = given.decode("latin-1") if isinstance(given, bytes) else given
        return text[:64]
    client = scope.get("client")
    return str(client[0]) if isinstance(client, list | tuple) and client else "unknown"


class ApiKey(HTTPBearer):
    """The security dependency: the request's ``Principal``, or a 401 (problem+json).

    The principal is also left in the request's scope for the route (``principal``).
    """

    async def __call__(self, request: Request) -> Principal:  # type: ignore[override]
        ring: KeyRing = request.app.state.keys
        scope = request.scope
        header = given = None
        for name, value in scope["headers"]:  # one pass, no Headers object: every request
            if name == b"authorization":
                header = value
            elif name == b"x-client-id":
                given = value
        who = ring.check(header, _client(scope, given))
        scope[_PRINCIPAL] = who
        return who


#: Where ``api_key`` leaves the principal in the request's scope.
_PRINCIPAL = "bilatune.principal"


api_key = ApiKey(
    auto_error=False,
    scheme_name="HTTPBearer",
    description="Required on /v1 routes and /metrics when the service has keys "
    "(BILATUNE_API_KEY, BILATUNE_API_KEYS): exactly 'Authorization: Bearer <key>'.",
)

#: The dependencies of every route behind the key.
AUTH = [Security(api_key)]


def principal(request: Request) -> Principal:
    """The principal ``api_key`` found for this request."""
    who: Principal = request.scope[_PRINCIPAL]
    return who
