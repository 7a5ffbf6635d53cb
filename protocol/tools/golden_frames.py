#!/usr/bin/env python3
"""The golden frames of tests/golden.rs, computed independently of the Rust crate.

Written from SPEC.md alone: the NIST SP 800-108 epoch-key derivation and the frame MAC with
Python's `cryptography` (AES-128-CMAC), the CRC-16/IBM-3740 and COBS by hand. Run it after a
deliberate change of the wire format and compare with the constants in tests/golden.rs.

    pip install cryptography && python3 protocol/tools/golden_frames.py
"""
import struct

from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

TEAM_KEY = b"hetform test key"
VERSION = 2
EPOCH_SLOTS = 1 << 16


def cmac(key: bytes, data: bytes) -> bytes:
    c = CMAC(algorithms.AES(key))
    c.update(data)
    return c.finalize()


def epoch_key(team: bytes, epoch: int) -> bytes:
    # SP 800-108r1 counter mode, PRF = AES-CMAC, one block: [1]_32 | label | 0x00 | context | [L]_32
    return cmac(team, struct.pack(">I", 1) + b"hetform epoch key" + b"\x00"
                + struct.pack(">I", epoch) + struct.pack(">I", 128))


def crc16_ibm_3740(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def cobs(data: bytes) -> bytes:
    out, block = bytearray(), bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block = bytearray()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block = bytearray()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def frame(sender: int, slot: int, index: int, body: bytes) -> bytes:
    signed = bytes([VERSION, sender]) + struct.pack("<I", slot) + bytes([index]) + body
    mac = cmac(epoch_key(TEAM_KEY, slot // EPOCH_SLOTS), signed)[:4]
    checked = signed + mac
    raw = checked + struct.pack("<H", crc16_ibm_3740(checked))
    return cobs(raw) + b"\x00"


def show(name: str, wire: bytes) -> None:
    print(f"{name} ({len(wire)} bytes):")
    print("    " + ", ".join(f"0x{b:02x}" for b in wire))


if __name__ == "__main__":
    print("epoch key 258:", epoch_key(TEAM_KEY, 258).hex())
    pose_body = bytes([0x00, 0xD0, 0x0F, 0x03, 0xB7, 0x17, 0xC8, 0xE0, 0x90, 0xA0, 0xFF])
    show("pose frame: sender 3, slot 0x01020304, index 2", frame(3, 0x0102_0304, 2, pose_body))
    heartbeat_body = bytes([0x05, 0x00, 0x02, 0xD7, 0x04, 0x00, 0x00, 0x01, 0x19, 0x0F, 0x50])
    show("heartbeat frame: sender 0, slot 7, index 0", frame(0, 7, 0, heartbeat_body))
