#!/usr/bin/env python3
"""Writes an endless-looking TI demo UART stream to stdout for the gateway tests: the first frame
of FILE (a stream as `mmplace bench pipeline --write-inputs` writes it) repeated FRAMES times with
frame numbers 1, 2, …, and, from a fixed seed, garbage between frames and truncated frames.

  uart-stream.py FILE --frames N [--garbage-every K] [--truncate-every K]

Every K-th frame (K > 0) is preceded by 1–64 garbage bytes, or cut short at a random point;
what the decoder must then report is printed as JSON on stderr: frames that arrive whole, the
frame-number gaps the cut frames leave, the cut frames, the garbage bytes written.
"""
import argparse
import json
import random
import struct
import sys

MAGIC = bytes([2, 1, 4, 3, 6, 5, 8, 7])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("file")
    p.add_argument("--frames", type=int, required=True)
    p.add_argument("--garbage-every", type=int, default=0)
    p.add_argument("--truncate-every", type=int, default=0)
    a = p.parse_args()
    data = open(a.file, "rb").read()
    if data[:8] != MAGIC:
        sys.exit(f"uart-stream: {a.file} does not start with the demo's magic word")
    # Header: magic, version, total packet length, platform, frame number, … (little-endian u32s).
    total = struct.unpack_from("<I", data, 12)[0]
    frame = bytearray(data[:total])
    rng = random.Random(1)
    out = sys.stdout.buffer
    whole = gaps = garbage = cut = 0
    last_whole = 0
    for number in range(1, a.frames + 1):
        if a.garbage_every and number % a.garbage_every == 0:
            # Bytes that cannot form the magic word (it starts with 0x02).
            junk = bytes(rng.choice(range(0x10, 0x100)) for _ in range(rng.randint(1, 64)))
            out.write(junk)
            garbage += len(junk)
        struct.pack_into("<I", frame, 20, number)
        # Never cut the last frame: the stream's end flushes what is buffered.
        if a.truncate_every and number % a.truncate_every == 0 and number < a.frames:
            out.write(frame[: rng.randint(48, total - 1)])
            cut += 1
            continue
        out.write(frame)
        gaps += number - last_whole - 1
        last_whole = number
        whole += 1
    out.flush()
    print(json.dumps({"frames": whole, "frame_number_gaps": gaps, "cut_frames": cut, "garbage_bytes": garbage}), file=sys.stderr)


if __name__ == "__main__":
    main()
