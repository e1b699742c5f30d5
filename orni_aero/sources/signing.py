# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""MAVLink 2 signing of the node's live link (mavlink.signing.*): the key
from its file, and the link set up with it.

The key file holds either a passphrase, hashed with SHA-256 to the 32-byte
key as MAVProxy's ``signing setup`` and Mission Planner do, or the key as 64
hex digits. The key lives in memory only: never in a parameter, a log, a
bag, the diagnostics or a JSON summary (the parameter is the file's path).
Timestamps follow the MAVLink 2 signing rules: 10 us units since
2015-01-01, never going back on a link (pymavlink counts them up per
frame; a reopened link starts at the later of the clock and the last one
sent)."""

from __future__ import annotations

import hashlib
import os
import stat
import string
import time

from orni_aero.sources.common import SourceError

#: The signing epoch (2015-01-01 UTC) [Unix s], and the timestamp's unit [s].
SIGNING_EPOCH, SIGNING_TICK_S = 1420070400, 1e-5
#: The most bytes a key file may have (a passphrase is a line).
MAX_KEY_FILE_BYTES = 4096
#: A passphrase of this many hex digits or more, all hex, looks like a key
#: mistyped (63 or 65 digits): taken as a passphrase, with a warning.
HEX_LOOKING = 32


def passphrase_key(passphrase: str) -> bytes:
    """The 32-byte key of a passphrase: SHA-256 of its ASCII bytes."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def read_key_file(path: str) -> tuple[bytes, str | None]:
    """(key, warning) from a key file: SourceError (exit 2) where it is
    missing, unreadable or malformed; a warning where others may read it.
    Never says the key or the passphrase."""
    name = "mavlink.signing.key_file"
    try:
        info = os.stat(path)
    except OSError as exc:
        # The value is not echoed: a passphrase put in the parameter by
        # mistake (it takes the file's path) would be printed.
        raise SourceError(f"{name}: cannot read the file it names ({exc.strerror or exc}); "
                          "it takes the path of a key file, never the key itself") from None
    try:
        if not stat.S_ISREG(info.st_mode):
            raise SourceError(f"{name}: {path} is not a regular file")
        with open(path, "rb") as f:
            data = f.read(MAX_KEY_FILE_BYTES + 1)
    except OSError as exc:
        raise SourceError(f"{name}: {path}: cannot read it: {exc.strerror or exc}") from None
    if len(data) > MAX_KEY_FILE_BYTES:
        raise SourceError(f"{name}: {path}: more than {MAX_KEY_FILE_BYTES} bytes; expected a "
                          "passphrase or 64 hex digits")
    try:
        # Whitespace around the line is no part of it (an editor's trailing
        # space or newline would otherwise make another key).
        text = data.decode("ascii").strip()
    except UnicodeDecodeError:
        raise SourceError(f"{name}: {path}: not ASCII text; expected a passphrase or 64 hex "
                          "digits") from None
    if not text or "\n" in text or any(c not in string.printable for c in text):
        raise SourceError(f"{name}: {path}: expected one line, a passphrase or 64 hex digits")
    hex_looking = all(c in string.hexdigits for c in text) and len(text) >= HEX_LOOKING
    warnings = []
    if len(text) == 64 and hex_looking:
        key = bytes.fromhex(text)
    else:
        key = passphrase_key(text)
        if hex_looking:
            warnings.append(f"{name}: {path} holds {len(text)} hex digits, not a key's 64: "
                            "taken as a passphrase (another key); check the file")
    if info.st_mode & (stat.S_IRGRP | stat.S_IROTH):
        warnings.append(f"{name}: {path} is readable by others (mode "
                   f"{stat.S_IMODE(info.st_mode):03o}): anyone who reads it can command the "
                   f"vehicle; chmod 600 {path}")
    return key, "; ".join(warnings) or None


def signing_timestamp(now: float | None = None) -> int:
    """The signing timestamp of a Unix time (now)."""
    now = time.time() if now is None else now
    return int(max(now - SIGNING_EPOCH, 0.0) / SIGNING_TICK_S)


class LinkSigning:
    """The key, link id and policy of a signed link, set up on each
    pymavlink connection by its role ("link", again after a reconnect, and
    "forward", the forward endpoint): outgoing frames signed, in MAVLink 2;
    incoming unsigned ones accepted unless ``require_signed`` (then
    pymavlink rejects them, and ``rejected`` counts them)."""

    def __init__(self, key: bytes, link_id: int, require_signed: bool):
        self._key, self.link_id, self.require_signed = key, link_id, require_signed
        self._by_role: dict[str, object] = {}
        self._rejected_before = 0
        self._last_timestamp = 0

    def __repr__(self) -> str:  # never the key
        return f"LinkSigning(link_id={self.link_id}, require_signed={self.require_signed})"

    def set_up(self, connection, role: str) -> None:
        old = self._by_role.get(role)
        if old is not None:  # a reopened link: its count kept, its timestamps go on
            self._rejected_before += old.mav.signing.reject_count
            self._last_timestamp = max(self._last_timestamp, old.mav.signing.timestamp)
        if connection.WIRE_PROTOCOL_VERSION != "2.0":
            # Signing is MAVLink 2's: switched now, not at the first frame
            # heard (pymavlink's switch makes a new, unsigned MAVLink).
            connection.auto_mavlink_version(b"\xfd")
        self._by_role[role] = connection
        connection.setup_signing(
            self._key, sign_outgoing=True,
            allow_unsigned_callback=lambda mav, msg_id: not self.require_signed,
            initial_timestamp=max(signing_timestamp(), self._last_timestamp + 1),
            link_id=self.link_id)

    @property
    def rejected(self) -> int:
        """Unsigned (or badly signed) frames dropped, on every connection."""
        return self._rejected_before + sum(c.mav.signing.reject_count
                                           for c in self._by_role.values())


def link_signing(cfg) -> tuple[LinkSigning | None, str | None]:
    """The signing of ``cfg`` (None: unsigned) and a warning about its key
    file, if any."""
    mav = cfg.mavlink
    if mav["signing.key_file"] == "-":
        return None, None
    key, warning = read_key_file(mav["signing.key_file"])
    return LinkSigning(key, mav["signing.link_id"], mav["signing.require_signed"]), warning
