"""MAVLink 2 message signing: the shared key, its file, and a pymavlink parser set up to sign
what it sends and accept only what is signed with the key.

A key is 32 random bytes, kept in a file as 64 hexadecimal digits (`groundstation keygen`,
mode 0600); a key file readable by group or others, or a trivial key (fewer than
`KEY_DISTINCT` different bytes: all zeros, a repeated byte), is refused. Both ends of a link
load the same file (`--signing-key FILE`). A signed end accepts no unsigned message, no
message signed with another key, and no replay, except RADIO_STATUS, which radios insert
unsigned (the MAVLink signing guide). The signature's timestamp counts 10 us since
2015-01-01 (MAVLink's epoch), started from the wall clock.

Replays are judged by one `ReplayTable` per end, shared by all its links (a packet captured
on one link is a replay on another): it keeps the newest timestamp of each signed stream
(the sender's link id, system and component) and refuses anything not newer; a stream it has
not seen starts at most `NEW_STREAM_SLACK` behind the wall clock, and no timestamp is taken
more than `FUTURE_LIMIT` ahead of it (one stamped a year ahead would otherwise shut out
every later stream). A vehicle keeps its table across restarts (`ReplayTable.save`, in the
user's cache, by the key's digest), so a command captured before a restart does not replay
after it.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import stat
import time
from pathlib import Path
from typing import Any

from common.mavlink.dialect import mavlink

__all__ = [
    "KEY_BYTES",
    "ReplayTable",
    "SigningKeyError",
    "passphrase_key",
    "read_key",
    "rejected",
    "sign",
    "stamp_now",
    "write_key",
]

KEY_BYTES = 32
MAVLINK_EPOCH = 1420070400  # 2015-01-01T00:00:00Z, the signature timestamps' zero
UNSIGNED_ALLOWED = {mavlink.MAVLINK_MSG_ID_RADIO_STATUS}
NEW_STREAM_SLACK = 6_000_000
"""[10 us] How far behind the wall clock a new stream may start: one minute."""
FUTURE_LIMIT = 60_000_000
"""[10 us] How far ahead of the wall clock a timestamp may be: ten minutes (clocks of two
machines at a field differ; a year does not)."""
KEY_DISTINCT = 8
PASSPHRASE_MIN = 16
"""A key with fewer different bytes than this is trivial (all zeros, one byte repeated)."""


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message names it and says why, in one line."""


def passphrase_key(passphrase: str) -> bytes:
    """The key MAVProxy derives from a passphrase (`signing key PASSPHRASE`): SHA-256 of
    its ASCII bytes. At least `PASSPHRASE_MIN` characters: a key is as strong as its
    passphrase."""
    if len(passphrase) < PASSPHRASE_MIN:
        raise SigningKeyError(f"a passphrase of at least {PASSPHRASE_MIN} characters, please")
    if not passphrase.isascii() or not passphrase.isprintable() or " " in passphrase:
        raise SigningKeyError("a passphrase of printable ASCII without spaces (as MAVProxy's)")
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def write_key(path: str | Path, key: bytes | None = None) -> bytes:
    """Write `key` (a new random one if None) to `path`, readable by its owner only; never
    over an existing file."""
    if key is None:
        key = secrets.token_bytes(KEY_BYTES)
        while len(set(key)) < KEY_DISTINCT:  # (one draw in 10^40)
            key = secrets.token_bytes(KEY_BYTES)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise SigningKeyError(f"{path}: exists already (a key is never overwritten)") from None
    except OSError as exc:
        raise SigningKeyError(f"{path}: {exc.strerror or exc}") from None
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(key.hex() + "\n")
    return key


def read_key(path: str | Path) -> bytes:
    """The key in file `path`."""
    try:
        text = Path(path).read_text(encoding="ascii").strip()
    except FileNotFoundError:
        raise SigningKeyError(f"{path}: no such key file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"{path}: cannot read: {getattr(exc, 'strerror', exc)}") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(f"{path}: not a key (64 hexadecimal digits)") from None
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"{path}: a key has {KEY_BYTES} bytes, this one {len(key)}")
    if len(set(key)) < KEY_DISTINCT:
        raise SigningKeyError(f"{path}: a trivial key; make one with groundstation keygen")
    if os.stat(path).st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(
            f"{path}: readable by others than its owner (chmod 600 {path}): anyone who reads "
            "it commands the vehicle"
        )
    return key


def wall_ticks() -> int:
    """The wall clock as a signature timestamp [10 us since MAVLink's epoch]."""
    return int((time.time() - MAVLINK_EPOCH) * 100_000)


class ReplayTable:
    """The newest accepted timestamp of each signed stream (link id, system, component) of
    one end, shared by all its links, and the newest this end has signed with (`outgoing`);
    kept in `path` if given (`save`, and read back at start)."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self.streams: dict[tuple[int, int, int], int] = {}
        self.outgoing = 0
        if path is not None and path.exists():
            try:
                saved = json.loads(path.read_text(encoding="utf-8"))
                self.outgoing = int(saved.get("outgoing", 0))
                for key, value in saved.get("streams", {}).items():
                    link_id, system, component = (int(v) for v in key.split(","))
                    self.streams[link_id, system, component] = int(value)
            except (OSError, ValueError, AttributeError):
                pass  # unreadable: start afresh; the wall-clock bounds still hold

    @classmethod
    def kept_for(cls, key: bytes, owner: int, directory: Path | None = None) -> ReplayTable:
        """The table of the end with system id `owner` signing with `key`, kept in the
        user's cache (`directory` instead, if given) under the key's digest (never the key)."""
        base = directory or Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
        digest = hashlib.sha256(key).hexdigest()[:16]
        return cls(base / "hummingbird-gcs" / "signing" / f"{digest}-{owner}.json")

    def accept(self, stream: tuple[int, int, int], timestamp: int) -> bool:
        """A validly signed packet of `stream` stamped `timestamp`: taken (and remembered)
        unless it is a replay, older than a new stream may start, or from the future."""
        now = wall_ticks()
        if timestamp > now + FUTURE_LIMIT:
            return False
        last = self.streams.get(stream)
        if timestamp <= (last if last is not None else now - NEW_STREAM_SLACK):
            return False
        self.streams[stream] = timestamp
        return True

    def save(self) -> None:
        """Write the table (through a temporary file and a rename); OSError if it cannot."""
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        doc = {
            "outgoing": self.outgoing,
            "streams": {",".join(map(str, k)): v for k, v in self.streams.items()},
        }
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps(doc), encoding="utf-8")
        os.replace(tmp, self.path)


def sign(mav: Any, key: bytes, table: ReplayTable | None = None, link_id: int = 0) -> None:
    """Set up pymavlink parser `mav` (a `mavlink.MAVLink`) to sign everything it packs and
    to accept only what is signed with `key`, replays judged by `table` (the end's, shared
    by its links; a table of its own if None)."""
    s = mav.signing
    s.secret_key = key
    s.link_id = link_id
    s.sign_outgoing = True
    replays = table if table is not None else ReplayTable()
    s.replay_table = replays
    stamp_now(mav)
    s.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED
    # pymavlink's own check records a stream's timestamp before it checks the signature, so
    # one forged packet with a late timestamp would shut out the real sender; this one
    # believes a timestamp only once the signature is right
    mav.check_signature = lambda msgbuf, src_system, src_component: _verified(
        mav, replays, msgbuf, src_system, src_component
    )


def stamp_now(mav: Any) -> None:
    """Bring a signing parser's timestamp up to the wall clock before it packs (and past
    the newest it signed with before a restart): pymavlink adds one tick per message only,
    so a vehicle up for minutes would otherwise sign with a time a ground station that
    starts later takes for a stale stream, and refuses."""
    s = mav.signing
    if s.secret_key is None:
        return  # not signing: every message of an unsigned link comes here, at no cost
    table = s.replay_table
    s.timestamp = max(s.timestamp, wall_ticks(), table.outgoing + 1)
    table.outgoing = s.timestamp


def _verified(
    mav: Any, table: ReplayTable, msgbuf: bytes, src_system: int, src_component: int
) -> bool:
    """The signature of a received packet is the key's, and `table` takes its timestamp
    (`ReplayTable.accept`: not a replay, not too old for a new stream, not from the future)."""
    s = mav.signing
    digest = hashlib.sha256(s.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
        return False
    timestamp = int.from_bytes(msgbuf[-12:-6], "little")
    return table.accept((msgbuf[-13], src_system, src_component), timestamp)


def rejected(mav: Any) -> int:
    """Messages `mav` has refused for their signature so far: unsigned, signed with another
    key, or replayed."""
    return int(mav.signing.reject_count)
