#!/usr/bin/env python3
"""Writes the inputs of the browser-vs-native check (tests/fixtures/browser/), from the formats'
descriptions and the FMCW formulas, independently of the Rust code:

- uart_stream.bin: a TI out-of-box demo UART stream (SDK 3.x header, xWR16xx) for
  tests/fixtures/point_targets.cfg (8 virtual antennas, 256 range bins): frames 1, 2, 4, 5 (one
  frame-number gap), each with TLV 1 (two detected points, x/y/z/doppler float32) and TLV 4 (azimuth
  static heatmap: int16 imaginary then real, range-major, antenna fastest), and 37 bytes of garbage
  between frames 1 and 2.
- paper_targets.{cfg,bin}: an AWR1642 DCA1000 capture (2 lanes, Q first) of static point targets
  at the paper's chirp (1024 samples at 10 Msps, 30 MHz/us: 768 range bins reach 37 m) with only
  2 loops, so that 3 frames fit in 192 KiB: the shipped encoder's 32 x 512 input fits it.

Run: python3 scripts/make_browser_fixtures.py   (deterministic; no third-party packages)"""
import cmath
import math
import pathlib
import random
import struct

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "browser"
MAGIC = bytes([2, 1, 4, 3, 6, 5, 8, 7])


def uart_frame(number, rng, antennas=8, range_bins=256):
    heatmap = b"".join(
        struct.pack("<hh", rng.randint(-3000, 3000), rng.randint(-3000, 3000)) for _ in range(range_bins * antennas)
    )
    points = struct.pack("<8f", 1.5, 2.25, 0.0, -0.5, -3.0, 7.75, 0.25, 1.0)
    tlvs = [(1, points), (4, heatmap)]
    body = b"".join(struct.pack("<II", t, len(p)) + p for t, p in tlvs)
    total = -(-(40 + len(body)) // 32) * 32
    # version SDK 3.5.0.4, totalPacketLen, platform, frame, cpu cycles, objects, TLVs, subframe
    header = MAGIC + struct.pack("<8I", 0x03050004, total, 0xA1642, number, 123456 * number, 2, len(tlvs), 0)
    return (header + body).ljust(total, b"\0")


PAPER_CFG = """% mmplace browser fixture: AWR1642 at the paper's chirp, 2 loops, SDK LVDS streaming (Q first)
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 3 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
profileCfg 0 77 7 6 110 0 0 30 1 1024 10000 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 2
frameCfg 0 1 2 0 100 1 0
lvdsStreamCfg -1 0 1 0
sensorStart
"""
C, SLOPE, FS, N, LOOPS, NRX, TXS, FRAMES = 299792458.0, 30e12, 10e6, 1024, 2, 4, 2, 3
# (range m, sin(azimuth), amplitude); each frame moves the targets 0.3 m closer.
TARGETS = [(4.0, 0.0, 1500.0), (10.0, 0.5, 1200.0), (18.0, -0.35, 1000.0), (25.0, 0.8, 900.0)]


def paper_capture(rng):
    words = []
    for frame in range(FRAMES):
        for _ in range(LOOPS):
            for tx in range(TXS):
                for rx in range(NRX):
                    v = tx * NRX + rx
                    rot = [
                        (cmath.exp(2j * math.pi * (2 * SLOPE * (r - 0.3 * frame) / C) / FS), a * cmath.exp(1j * (0.7 * k - math.pi * v * s)))
                        for k, (r, s, a) in enumerate(TARGETS)
                    ]
                    s = []
                    for n in range(N):
                        z = sum(a0 * step**n for step, a0 in rot) + complex(rng.gauss(0, 20), rng.gauss(0, 20))
                        q = lambda x: max(-32768, min(32767, int(round(x))))
                        s.append((q(z.real), q(z.imag)))
                    for g in range(N // 2):
                        (i0, q0), (i1, q1) = s[2 * g], s[2 * g + 1]
                        words += [q0, q1, i0, i1]  # 2 lanes, Q first: Q0 Q1 I0 I1
    return struct.pack("<%dh" % len(words), *words)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rng = random.Random(20261216)
    stream = uart_frame(1, rng) + bytes(rng.randrange(256) for _ in range(37))
    stream += uart_frame(2, rng) + uart_frame(4, rng) + uart_frame(5, rng)
    (OUT / "uart_stream.bin").write_bytes(stream)
    (OUT / "paper_targets.cfg").write_text(PAPER_CFG)
    (OUT / "paper_targets.bin").write_bytes(paper_capture(random.Random(1024)))


if __name__ == "__main__":
    main()
