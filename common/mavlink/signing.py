"""MAVLink 2 message signing: the shared key, its file, and a pymavlink parser set up to sign
what it sends and accept only what is signed with the key.

A key is 32 random bytes, kept in a file as 64 hexadecimal digits (`groundstation keygen`,
mode 0600). Both ends of a link load the same file (`--signing-key FILE`). A signed end
accepts no unsigned message, no message signed with another key, and no replay (pymavlink
keeps the newest timestamp of each link, system and component, and refuses anything not
newer), except RADIO_STATUS, which radios insert unsigned (the MAVLink signing guide). The
signature's timestamp counts 10 us since 2015-01-01 (MAVLink's epoch), started from the
wall clock.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import time
from pathlib import Path
from typing import Any

from common.mavlink.dialect import mavlink

__all__ = [
    "KEY_BYTES",
    "SigningKeyError",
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
"""[10 us] How far behind our time a new stream may start: one minute."""


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message names it and says why, in one line."""


def write_key(path: str | Path) -> bytes:
    """Make a new key and write it to `path` (readable by its owner only); never over an
    existing file."""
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
    return key


def sign(mav: Any, key: bytes, link_id: int = 0) -> None:
    """Set up pymavlink parser `mav` (a `mavlink.MAVLink`) to sign everything it packs and
    to accept only what is signed with `key`."""
    s = mav.signing
    s.secret_key = key
    s.link_id = link_id
    s.sign_outgoing = True
    stamp_now(mav)
    s.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED
    # pymavlink's own check records a stream's timestamp before it checks the signature, so
    # one forged packet with a late timestamp would shut out the real sender; this one
    # believes a timestamp only once the signature is right
    mav.check_signature = lambda msgbuf, src_system, src_component: _verified(
        mav, msgbuf, src_system, src_component
    )


def stamp_now(mav: Any) -> None:
    """Bring a signing parser's timestamp up to the wall clock before it packs: pymavlink
    adds one tick per message only, so a vehicle up for minutes would otherwise sign with
    a time a ground station that starts later takes for a stale stream, and refuses."""
    if mav.signing.secret_key is None:
        return  # not signing: every message of an unsigned link comes here, at no cost
    now = int((time.time() - MAVLINK_EPOCH) * 100_000)
    mav.signing.timestamp = max(mav.signing.timestamp, now)


def _verified(mav: Any, msgbuf: bytes, src_system: int, src_component: int) -> bool:
    """The signature of a received packet is the key's, and its timestamp is newer than the
    last of its stream (link, system, component): not a replay; a new stream at most a
    minute behind our time (the MAVLink signing rules)."""
    s = mav.signing
    digest = hashlib.sha256(s.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
        return False
    timestamp = int.from_bytes(msgbuf[-12:-6], "little")
    stream = (msgbuf[-13], src_system, src_component)
    last = s.stream_timestamps.get(stream)
    if timestamp <= (last if last is not None else s.timestamp - NEW_STREAM_SLACK):
        return False
    s.stream_timestamps[stream] = timestamp
    if timestamp > s.timestamp:  # noqa: PLR1730 - written only when larger: packing increments it
        s.timestamp = timestamp
    return True


def rejected(mav: Any) -> int:
    """Messages `mav` has refused for their signature so far: unsigned, signed with another
    key, or replayed."""
    return int(mav.signing.reject_count)
