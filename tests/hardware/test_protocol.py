"""Protocol 2.0 packets against the e-Manual's vectors and ROBOTIS' own SDK implementation."""

from __future__ import annotations

from dynamixel_sdk import Protocol2PacketHandler
from hypothesis import given
from hypothesis import strategies as st

from sim2d.hardware.protocol import (
    Instruction,
    PacketParser,
    add_stuffing,
    crc16,
    encode_packet,
    encode_status,
    remove_stuffing,
)

SDK = Protocol2PacketHandler()


def test_crc_of_emanual_ping_packet():
    # e-Manual, Protocol 2.0, "Ping" example: FF FF FD 00 01 03 00 01 19 4E
    assert crc16(bytes.fromhex("FFFFFD0001030001")) == 0x4E19
    assert encode_packet(1, Instruction.PING) == bytes.fromhex("FFFFFD0001030001194E")


def test_crc_of_emanual_ping_status_packet():
    # e-Manual: ID 1 answers model 1030 (0x0406), firmware 38 -> ... 65 5D
    assert encode_status(1, 0, bytes([0x06, 0x04, 0x26])) == bytes.fromhex(
        "FFFFFD00010700550006042665 5D".replace(" ", "")
    )


def test_crc_of_emanual_read_packet():
    # e-Manual "Read" example: read 4 bytes at 132 from ID 1 -> CRC 1D 15
    assert encode_packet(1, Instruction.READ, bytes([0x84, 0x00, 0x04, 0x00])).hex() == (
        "fffffd0001070002840004001d15"
    )


@given(st.binary(max_size=300))
def test_crc_matches_the_sdk(data):
    assert crc16(data) == SDK.updateCRC(0, list(data), len(data))


@given(st.binary(max_size=200))
def test_stuffing_round_trip(body):
    assert remove_stuffing(add_stuffing(body)) == body


@given(st.lists(st.sampled_from([0xFF, 0xFD, 0x00, 0x01]), max_size=60))
def test_stuffing_matches_the_sdk(param_bytes):
    body = bytes([Instruction.WRITE, *param_bytes])
    # the SDK stuffs a whole packet in place: header, id, length, body, crc placeholder
    n = len(body) + 2
    packet = [0xFF, 0xFF, 0xFD, 0x00, 1, n & 0xFF, n >> 8, *body, 0, 0]
    sdk = SDK.addStuffing(packet)
    assert bytes(sdk[7:-2]) == add_stuffing(body)


def test_stuffed_header_never_appears_in_a_packet():
    wire = encode_packet(3, Instruction.WRITE, bytes([0x10, 0x00, 0xFF, 0xFF, 0xFD, 0x07]))
    assert wire[4:].find(bytes.fromhex("FFFFFD00")) == -1
    assert wire[7:-2] == bytes([Instruction.WRITE, 0x10, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x07])


@given(
    st.lists(st.tuples(st.integers(0, 252), st.binary(max_size=40)), min_size=1, max_size=5),
    st.integers(1, 17),
)
def test_parser_reassembles_packets_split_anywhere(packets, chunk):
    wire = b"".join(encode_packet(i, Instruction.WRITE, p) for i, p in packets)
    parser = PacketParser()
    out = []
    for k in range(0, len(wire), chunk):
        out += parser.feed(wire[k : k + chunk])
    assert [(p.dxl_id, p.params) for p in out] == [(i, bytes(p)) for i, p in packets]


def test_parser_drops_a_corrupted_packet_and_keeps_the_next():
    good = encode_packet(1, Instruction.PING)
    bad = bytearray(encode_packet(2, Instruction.PING))
    bad[-1] ^= 0x55
    parser = PacketParser()
    out = parser.feed(bytes(bad) + good)
    assert [p.dxl_id for p in out] == [1]
    assert parser.crc_errors == 1


def test_parser_decodes_the_status_error_byte():
    (p,) = PacketParser().feed(encode_status(7, 0x06, b"\x01\x02"))
    assert p.is_status and p.error == 6 and p.params == b"\x01\x02"
