"""The SSC-32 style protocol: exact command bytes, reply parsing, command parsing."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sgoce_dist.robot import ssc32
from sgoce_dist.robot.ssc32 import Move, ProtocolError


def test_encoding_is_the_documented_syntax():
    assert ssc32.move_line([0, 5], [1500, 1234], [750, 100]) == b"#0P1500S750#5P1234S100\r"
    assert ssc32.query_line([0, 1], ["VA", "A"]) == b"QP0QP1VAA\r"  # spaces are optional
    assert ssc32.parse_command(b"QP0QP1VAA").queries == (("QP", 0), ("QP", 1), ("VA", None),
                                                         ("A", None))
    # worst case per tick: "#<ch>P2500S20000" per servo + CR, and the query line
    assert ssc32.tick_bytes([0, 11], ["VA"]) == len("#0P2500S20000#11P2500S20000\r") + len(
        "QP0QP11VA\r")
    assert ssc32.reply_length([0, 1], ["VA", "A"]) == 4


def test_reply_parsing():
    r = ssc32.parse_reply(bytes([150, 200, 77]) + b"1", [0, 1], ["VA", "A"])
    assert r.pulses == (1500, 2000) and r.inputs == (77, 1)
    with pytest.raises(ProtocolError, match="3 bytes, expected 4"):
        ssc32.parse_reply(bytes([150, 200, 77]), [0, 1], ["VA", "A"])
    with pytest.raises(ProtocolError, match="digital input A"):
        ssc32.parse_reply(bytes([150, 200, 77, 7]), [0, 1], ["VA", "A"])
    with pytest.raises(ProtocolError, match="out of range"):
        ssc32.parse_reply(bytes([3, 200, 77]) + b"0", [0, 1], ["VA", "A"])


def test_command_parsing_as_a_controller_does():
    c = ssc32.parse_command(b"#3 P1500 S750 #4P900 QP 3 QP4 VA B")
    assert c.moves == (Move(3, 1500, 750), Move(4, 900, None))
    assert c.queries == (("QP", 3), ("QP", 4), ("VA", None), ("B", None))
    assert ssc32.parse_command(b"ver").version
    assert ssc32.parse_command(b"STOP 7").stops == (7,)
    for bad in (b"#3S100", b"#40P1500", b"QP", b"XYZ", b"#1P" + b"1" * 600):
        with pytest.raises(ProtocolError):
            ssc32.parse_command(bad)


@given(st.lists(st.tuples(st.integers(0, 31), st.integers(500, 2500), st.integers(1, 20000)),
                min_size=1, max_size=32))
def test_move_lines_parse_back(moves):
    chans, pulses, speeds = zip(*moves, strict=True)
    line = ssc32.move_line(chans, pulses, speeds)
    assert line.endswith(b"\r")
    assert ssc32.parse_command(line[:-1]).moves == tuple(Move(*m) for m in moves)


@given(st.binary(max_size=80))
def test_garbage_lines_never_crash_the_parser(data):
    with contextlib.suppress(ProtocolError):
        ssc32.parse_command(data)
