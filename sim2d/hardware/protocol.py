"""DYNAMIXEL Protocol 2.0 packets: CRC-16, byte stuffing, instruction and status packets.

A Protocol 2.0 packet is ``FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS... | CRC_L CRC_H``.
``LEN`` counts the bytes after itself (instruction, parameters, CRC). The CRC is the
CRC-16 of polynomial 0x8005 (initial value 0, no reflection: "CRC-16/BUYPASS") over every
byte before it, header included. Inside the instruction + parameter field every ``FF FF FD``
is followed by an extra ``FD`` (byte stuffing) so that no header appears mid-packet; ``LEN``
counts the stuffed bytes. A status packet has instruction ``0x55`` and an error byte before
its parameters.

This module is what the emulator (:mod:`sim2d.hardware.emulator`) speaks; the driver talks
through ROBOTIS' dynamixel-sdk, so the two implementations check each other in the tests.

References
----------
ROBOTIS e-Manual, "DYNAMIXEL Protocol 2.0",
https://emanual.robotis.com/docs/en/dxl/protocol2/ (packet layout, CRC, stuffing, SYNC/BULK).
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "HEADER",
    "BROADCAST_ID",
    "Instruction",
    "StatusError",
    "Packet",
    "crc16",
    "add_stuffing",
    "remove_stuffing",
    "encode_packet",
    "encode_status",
    "PacketParser",
]

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
_STATUS = 0x55


class Instruction:
    """Protocol 2.0 instruction codes (e-Manual, "Instruction")."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class StatusError:
    """Error numbers of the status packet's error byte (bit 7 is the hardware alert)."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7
    ALERT = 0x80


def _crc_table(poly: int = 0x8005) -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ poly) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """CRC-16 of Protocol 2.0 (polynomial 0x8005, MSB first, initial value 0).

    Parameters
    ----------
    data : bytes
        The packet bytes before the CRC, header included.
    crc : int, optional
        Running value, to continue a CRC over several chunks.

    Returns
    -------
    int
        The 16-bit CRC; it is sent low byte first.

    Examples
    --------
    The e-Manual's PING to ID 1, ``FF FF FD 00 01 03 00 01`` + CRC ``19 4E``:

    >>> hex(crc16(bytes.fromhex("FFFFFD0001030001")))
    '0x4e19'
    """
    for b in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def add_stuffing(body: bytes | bytearray) -> bytes:
    """Insert ``FD`` after every ``FF FF FD`` in the instruction + parameter field.

    Parameters
    ----------
    body : bytes
        Instruction byte and parameters (no header, length or CRC).

    Examples
    --------
    >>> add_stuffing(bytes.fromhex("03FFFFFD01")).hex()
    '03fffffdfd01'
    """
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-2] == 0xFF and out[-3] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def remove_stuffing(body: bytes | bytearray) -> bytes:
    """Undo :func:`add_stuffing`: drop the ``FD`` that follows each ``FF FF FD``.

    Examples
    --------
    >>> remove_stuffing(bytes.fromhex("03fffffdfd01")).hex()
    '03fffffd01'
    """
    out = bytearray()
    i = 0
    n = len(body)
    while i < n:
        b = body[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-2] == 0xFF and out[-3] == 0xFF:
            if i + 1 < n and body[i + 1] == 0xFD:
                i += 1  # skip the stuffed byte
        i += 1
    return bytes(out)


def _frame(dxl_id: int, body: bytes) -> bytes:
    if not 0 <= dxl_id <= 0xFE:
        raise ValueError(f"`dxl_id` must be in 0..254, got {dxl_id}")
    stuffed = add_stuffing(body)
    length = len(stuffed) + 2
    packet = HEADER + bytes([dxl_id, length & 0xFF, length >> 8]) + stuffed
    crc = crc16(packet)
    return packet + bytes([crc & 0xFF, crc >> 8])


def encode_packet(dxl_id: int, instruction: int, params: bytes | bytearray = b"") -> bytes:
    """An instruction packet, stuffed and with its CRC.

    Examples
    --------
    >>> encode_packet(1, Instruction.PING).hex(" ").upper()
    'FF FF FD 00 01 03 00 01 19 4E'
    """
    return _frame(dxl_id, bytes([instruction]) + bytes(params))


def encode_status(dxl_id: int, error: int = 0, params: bytes | bytearray = b"") -> bytes:
    """A status packet (instruction ``0x55``) with error byte ``error``.

    Examples
    --------
    The e-Manual's PING reply of an XM430-W210 (model 1030 = ``0x0406``, firmware 38):

    >>> encode_status(1, 0, bytes([0x06, 0x04, 0x26])).hex(" ").upper()
    'FF FF FD 00 01 07 00 55 00 06 04 26 65 5D'
    """
    return _frame(dxl_id, bytes([_STATUS, error]) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """A decoded packet.

    Attributes
    ----------
    dxl_id : int
        Device ID (254 = broadcast).
    instruction : int
        Instruction code; ``0x55`` for a status packet.
    params : bytes
        Parameters after unstuffing; for a status packet the error byte is in ``error``.
    error : int
        Error byte of a status packet, 0 otherwise.
    """

    dxl_id: int
    instruction: int
    params: bytes = b""
    error: int = 0

    @property
    def is_status(self) -> bool:
        return self.instruction == _STATUS


@dataclass
class PacketParser:
    """Incremental decoder of a Protocol 2.0 byte stream.

    Bytes are fed as they arrive; complete packets come out. Garbage before a header is
    skipped; a packet whose CRC does not match is counted in ``crc_errors`` and dropped.

    Examples
    --------
    >>> p = PacketParser()
    >>> wire = encode_packet(1, Instruction.PING)
    >>> p.feed(b"\\x00" + wire[:5])
    []
    >>> p.feed(wire[5:])
    [Packet(dxl_id=1, instruction=1, params=b'', error=0)]
    """

    max_length: int = 1024
    crc_errors: int = 0
    _buf: bytearray = field(default_factory=bytearray, repr=False)

    def feed(self, data: bytes | bytearray) -> list[Packet]:
        """Append ``data`` and return every packet it completes."""
        self._buf.extend(data)
        out: list[Packet] = []
        while True:
            start = self._buf.find(HEADER)
            if start < 0:
                # keep a possible partial header at the end
                keep = 0
                for k in (3, 2, 1):
                    if self._buf.endswith(HEADER[:k]):
                        keep = k
                        break
                del self._buf[: len(self._buf) - keep]
                return out
            if start:
                del self._buf[:start]
            if len(self._buf) < 7:
                return out
            length = self._buf[5] | (self._buf[6] << 8)
            if length < 3 or length > self.max_length:
                del self._buf[:1]  # not a real header; resynchronise
                continue
            total = 7 + length
            if len(self._buf) < total:
                return out
            raw = bytes(self._buf[:total])
            crc = raw[-2] | (raw[-1] << 8)
            if crc16(raw[:-2]) != crc:
                self.crc_errors += 1
                del self._buf[:1]
                continue
            del self._buf[:total]
            body = remove_stuffing(raw[7:-2])
            inst = body[0]
            if inst == _STATUS and len(body) >= 2:
                out.append(Packet(raw[4], inst, body[2:], body[1]))
            else:
                out.append(Packet(raw[4], inst, body[1:]))
