#!/usr/bin/env python3
"""Write tests/fixtures/point_targets.{cfg,bin,json}: a small AWR1642 DCA1000 capture of static
point targets, synthesised here in plain Python straight from the FMCW formulas and the
DCA1000 byte-layout table (Q-first 2-lane, as the mmWave SDK streams it), independently of the
Rust code. The .json records where each target must appear in a 64-row heatmap.

Also tests/fixtures/point_targets_xwr14xx.{cfg,bin,json}: the same scene seen by an xWR14xx
(SDK 1.x `.cfg` with the four-field adcbufCfg, TX1 and TX3, an odd 225 samples per chirp) in
the 4-lane layout: per sample time the Q words of all RX, then their I words (Q first).

Run: python3 scripts/make_point_target_fixture.py   (deterministic; no third-party packages)
"""
import cmath, json, math, random, struct, pathlib

C = 299792458.0
OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures"

CFG = """% mmplace test fixture: AWR1642, 2 TX TDM, SDK LVDS streaming (Q first)
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 3 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
profileCfg 0 77 7 6 60 0 0 60 1 256 5000 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 2
frameCfg 0 1 8 0 100 1 0
lvdsStreamCfg -1 0 1 0
sensorStart
"""
F0, SLOPE, FS, N, LOOPS, NRX, CHIRP_TX = 77e9, 60e12, 5e6, 256, 8, 4, [0, 1]
FRAMES = 4
ANGLE_BINS = 64
# (range m, sin(azimuth), amplitude): azimuth positive to the left.
TARGETS = [(2.5, 0.0, 1500.0), (5.0, 0.5, 1200.0), (7.5, -0.35, 1000.0), (9.0, 0.8, 900.0)]


CFG_XWR14XX = """% mmplace test fixture: xWR14xx, SDK 1.x, TX1 and TX3 TDM (2 lambda apart), 4 LVDS lanes
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 5 0
adcCfg 2 1
adcbufCfg 0 1 0 1
profileCfg 0 77 7 6 60 0 0 60 1 225 5000 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 4
frameCfg 0 1 8 0 100 1 0
sensorStart
"""
N_XWR14XX, FRAMES_XWR14XX = 225, 2


def sample(frame, rx, tx, n, rng):
    z = 0j
    for k, (r, s, a) in enumerate(TARGETS):
        f_b = 2 * SLOPE * r / C
        v = tx * NRX + rx
        z += a * cmath.exp(1j * (2 * math.pi * f_b * n / FS + 0.7 * k - math.pi * v * s))
    z += complex(rng.gauss(0, 20), rng.gauss(0, 20))
    q = lambda x: max(-32768, min(32767, int(round(x))))
    return q(z.real), q(z.imag)


def main():
    rng = random.Random(1642)
    words = []
    for frame in range(FRAMES):
        for lp in range(LOOPS):
            for tx in CHIRP_TX:
                for rx in range(NRX):
                    s = [sample(frame, rx, tx, n, rng) for n in range(N)]
                    for g in range(N // 2):
                        (i0, q0), (i1, q1) = s[2 * g], s[2 * g + 1]
                        words += [q0, q1, i0, i1]  # Q first: Q0 Q1 I0 I1
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "point_targets.cfg").write_text(CFG)
    (OUT / "point_targets.bin").write_bytes(struct.pack("<%dh" % len(words), *words))
    write_expected("point_targets.json", FRAMES, N)

    # xWR14xx, 4 lanes: TX rank 0 = TX1, rank 1 = TX3 (the sample() phase uses the rank).
    rng = random.Random(1443)
    words = []
    for frame in range(FRAMES_XWR14XX):
        for lp in range(LOOPS):
            for tx in CHIRP_TX:
                s = [[sample(frame, rx, tx, n, rng) for n in range(N_XWR14XX)] for rx in range(NRX)]
                for n in range(N_XWR14XX):
                    words += [s[rx][n][1] for rx in range(NRX)]  # Q of RX0..RX3
                    words += [s[rx][n][0] for rx in range(NRX)]  # then I of RX0..RX3
    (OUT / "point_targets_xwr14xx.cfg").write_text(CFG_XWR14XX)
    (OUT / "point_targets_xwr14xx.bin").write_bytes(struct.pack("<%dh" % len(words), *words))
    # The range FFT is zero-padded to the next power of two, 256 points.
    write_expected("point_targets_xwr14xx.json", FRAMES_XWR14XX, 256)


def write_expected(name, frames, fft_size):
    spacing = C * FS / (2 * SLOPE * fft_size)
    expected = [
        {"range_m": r, "sin_azimuth": s, "row": ANGLE_BINS / 2 - ANGLE_BINS * s / 2, "column": r / spacing}
        for r, s, _ in TARGETS
    ]
    (OUT / name).write_text(json.dumps(
        {"frames": frames, "angle_bins": ANGLE_BINS, "range_bin_m": spacing, "targets": expected}, indent=2) + "\n")


if __name__ == "__main__":
    main()
