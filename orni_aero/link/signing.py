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
import hmac
import math
import os
import stat
import string
import time
from collections import Counter

from orni_aero.sources.common import SourceError

#: The signing epoch (2015-01-01 UTC) [Unix s], and the timestamp's unit [s].
SIGNING_EPOCH, SIGNING_TICK_S = 1420070400, 1e-5
#: How often the last timestamp sent is stored, and what is added to it
#: when it is read back [s] (ArduPilot's GCS_Signing: 30 s and 60 s).
STORE_PERIOD_S, STORE_MARGIN_S = 30.0, 60.0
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


#: The wall clock the signing starts from (a test may set it in 1970, as a
#: flight computer without a real-time clock boots).
WALL_CLOCK = time.time


def signing_timestamp(now: float | None = None) -> int:
    """The signing timestamp of a Unix time (now)."""
    now = WALL_CLOCK() if now is None else now
    return int(max(now - SIGNING_EPOCH, 0.0) / SIGNING_TICK_S)


#: How far behind the link's own timestamp a new stream's first frame may be
#: (MAVLink's signing rule: one minute, in 10 us ticks).
NEW_STREAM_WINDOW = 6_000_000
#: Frames heard before a key that none of them matches is said in words.
KEY_MISMATCH_AFTER = 20


class SignatureCheck:
    """The MAVLink 2 signature check of one pymavlink MAVLink, in the C
    library's order (mavlink_signature_check, and ArduPilot's with it): the
    signature first, and only a frame whose signature holds may touch the
    stream's timestamp. pymavlink's own stores the timestamp first, so one
    forged frame with a timestamp near 2^48 makes every genuine frame after
    it "old". Installed as the MAVLink's ``check_signature``; counts the
    rejections by reason (``rejections``) and the frames that passed."""

    def __init__(self, mav, rejections: Counter):
        self._signing = mav.signing
        self._unpack = mav.mav_sign_unpacker.unpack
        self.rejections = rejections

    def __call__(self, msgbuf, system: int, component: int) -> bool:
        signing = self._signing
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            self.rejections["bad signature"] += 1
            return False
        low, high = self._unpack(msgbuf[-12:-6])
        timestamp = low + (high << 32)
        stream = (msgbuf[-13], system, component)
        last = signing.stream_timestamps.get(stream)
        if last is None:
            if timestamp + NEW_STREAM_WINDOW < signing.timestamp:
                self.rejections["old timestamp"] += 1
                return False
        elif timestamp <= last:
            self.rejections["replayed timestamp"] += 1
            return False
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        self.rejections["good"] += 1
        return True


class LinkSigning:
    """The key, link id and policy of a signed link, set up on each
    pymavlink connection by its role ("link", again after a reconnect, and
    "forward", the forward endpoint): outgoing frames signed, in MAVLink 2;
    incoming frames checked in the C library's order (:class:`SignatureCheck`);
    unsigned ones accepted unless ``require_signed`` (then dropped). Counts
    by reason in ``rejections`` ("bad signature", "old timestamp", "replayed
    timestamp", "unsigned"; "good" for the frames that passed)."""

    def __init__(self, key: bytes, link_id: int, require_signed: bool,
                 clock: SigningClock | None = None):
        self._key, self.link_id, self.require_signed = key, link_id, require_signed
        self._by_role: dict[str, object] = {}
        self.rejections: Counter = Counter()
        self.clock = clock or SigningClock(None)

    def __repr__(self) -> str:  # never the key
        return f"LinkSigning(link_id={self.link_id}, require_signed={self.require_signed})"

    def _allow_unsigned(self, mav, msg_id) -> bool:
        # pymavlink asks this of an unsigned frame and of one whose
        # signature failed (counted by the check already).
        if not self.require_signed:
            return True
        self.rejections["unsigned"] += 1
        return False

    def set_up(self, connection, role: str) -> None:
        old = self._by_role.get(role)
        if old is not None:  # a reopened link: its timestamps go on
            self.clock.sent(old.mav.signing.timestamp)
        if connection.WIRE_PROTOCOL_VERSION != "2.0":
            # Signing is MAVLink 2's: switched now, not at the first frame
            # heard (pymavlink's switch makes a new, unsigned MAVLink).
            connection.auto_mavlink_version(b"\xfd")
        self._by_role[role] = connection
        connection.setup_signing(
            self._key, sign_outgoing=True, allow_unsigned_callback=self._allow_unsigned,
            initial_timestamp=self.clock.initial(), link_id=self.link_id)
        connection.mav.check_signature = SignatureCheck(connection.mav, self.rejections)

    def timestamp(self) -> int:
        """The latest signing timestamp sent on any connection."""
        return max((c.mav.signing.timestamp for c in self._by_role.values()), default=0)

    def keep_time(self, now: float) -> None:
        """Store the signing timestamp now and then (SigningClock)."""
        self.clock.sent(self.timestamp(), now)

    def autopilot_time(self, time_unix_usec: int) -> None:
        """The autopilot's SYSTEM_TIME: its Unix time, a floor for ours (a
        flight computer without a real-time clock boots in the past)."""
        if time_unix_usec > 0:
            floor = signing_timestamp(time_unix_usec * 1e-6)
            self.clock.sent(floor)
            for connection in self._by_role.values():
                signing = connection.mav.signing
                signing.timestamp = max(signing.timestamp, floor)

    @property
    def rejected(self) -> int:
        """Frames dropped by the signing, on every connection."""
        return sum(n for reason, n in self.rejections.items() if reason != "good")

    def problem(self) -> tuple[int, str] | None:
        """A key mismatch said in words: the autopilot signs, and none of its
        frames passed our key (ERROR where unsigned frames are dropped, as the
        link is then deaf; WARN where they are taken as unsigned)."""
        bad, good = self.rejections["bad signature"], self.rejections["good"]
        if bad >= KEY_MISMATCH_AFTER and good == 0:
            return (2 if self.require_signed else 1,
                    f"the autopilot's frames are signed with another key ({bad} bad "
                    "signatures, none good): check mavlink.signing.key_file against the "
                    "autopilot's key")
        return None


class SigningClock:
    """Signing timestamps that never go back, across restarts: the largest of
    the wall clock, the value stored in ``path`` (kept every
    STORE_PERIOD_S, and STORE_MARGIN_S added when it is read, as ArduPilot's
    GCS_Signing does), the last one sent, and the autopilot's own Unix time
    once heard (SYSTEM_TIME)."""

    def __init__(self, path: str | None):
        self.path = path
        self._last = 0
        self._stored_at = -math.inf
        if path:
            try:
                with open(path) as f:
                    stored = int(f.read().strip() or 0)
            except (OSError, ValueError):
                stored = 0
            if stored > 0:
                self._last = stored + int(STORE_MARGIN_S / SIGNING_TICK_S)

    def initial(self) -> int:
        """The timestamp a (re)opened connection starts at."""
        self._last = max(signing_timestamp(WALL_CLOCK()), self._last + 1)
        return self._last

    def sent(self, timestamp: int, now: float | None = None) -> None:
        """A timestamp used; stored where STORE_PERIOD_S has gone by."""
        self._last = max(self._last, timestamp)
        if not self.path or now is None or now - self._stored_at < STORE_PERIOD_S:
            return
        self._stored_at = now
        temporary = f"{self.path}.part"
        try:
            with open(temporary, "w") as f:
                f.write(f"{self._last}\n")
            os.replace(temporary, self.path)
        except OSError:
            pass  # a read-only disk: the wall clock and the autopilot's remain


def link_signing(cfg) -> tuple[LinkSigning | None, str | None]:
    """The signing of ``cfg`` (None: unsigned) and a warning about its key
    file, if any."""
    mav = cfg.mavlink
    if mav["signing.key_file"] == "-":
        return None, None
    key, warning = read_key_file(mav["signing.key_file"])
    clock = SigningClock(timestamp_file(mav["signing.key_file"]))
    return LinkSigning(key, mav["signing.link_id"], mav["signing.require_signed"],
                       clock), warning


def timestamp_file(key_file: str) -> str | None:
    """Where the last signing timestamp is kept: beside the key file
    (``KEY_FILE.timestamp``), where that folder is writable; else nowhere."""
    path = f"{key_file}.timestamp"
    return path if os.access(os.path.dirname(os.path.abspath(path)), os.W_OK) else None
