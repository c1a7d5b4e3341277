#!/usr/bin/env bash
# The gateway module under wasmtime (scripts/wasmtime-host.py on PyPI's wasmtime runtime, installed
# by scripts/tools.sh), against the native CLI on the same inputs:
# - `stream` on a capture and on a UART stream with garbage: the same frames, matches and counters,
#   descriptors within 1e-5, squared distances within 1e-5 (latencies differ);
# - `stream --stitch` on a simulated turntable capture: the same panoramas (frames, azimuths,
#   descriptors within 1e-5);
# - `heatmap`: the same .npy heatmaps within 1e-5; `pointcloud`: the same CFAR points; `index build` and `query`: the same matches
#   as native, and a map built by either, queried by the other with its own frames, gives each
#   frame its own entry and pose;
# - bad input: a wrong --format, garbage, a truncated frame, an empty and a closed pipe, a
#   missing or unreachable map: a clear error or a counted frame, never a trap;
# - an endless stream: 10 000 UART frames (garbage and cut frames among them) through a pipe, the
#   counters the generator expects, and linear memory no larger than after 1 000 frames;
# - the pure crates' own tests (core, baselines, index, the facade) built for wasm32-wasip1 and run under
#   wasmtime (CARGO_TARGET_WASM32_WASIP1_RUNNER=scripts/wasi-test-runner.sh).
# Usage: bash scripts/test-wasi.sh [PATH/TO/native/mmplace]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
python=$(wasmtime_python)
native=${1:-$CARGO_TARGET_DIR/debug/mmplace}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bash scripts/build-wasi.sh --out "$work/mmplace.wasm"
# One cranelift compile for all the runs below (each would otherwise take seconds).
"$python" scripts/wasmtime-host.py compile "$work/mmplace.wasm" -o "$work/mmplace.cwasm"
fixtures=tests/fixtures/browser
# The module sees the fixtures as fixtures/ and the scratch directory as work/.
wasi() { "$python" scripts/wasmtime-host.py run --allow-precompiled --dir "$fixtures::fixtures" --dir "$work::work" "$@"; }
guest() { local a=("${@//$fixtures/fixtures}"); printf '%s\n' "${a[@]//$work/work}"; }
mapfile_args() { mapfile -t guest_args < <(guest "$@"); }

compare_jsonl() { # native wasi name
  python3 - "$@" <<'PY'
import json, sys
native, wasi = ([json.loads(l) for l in open(f)] for f in sys.argv[1:3])
name = sys.argv[3]
assert len(native) == len(wasi) and len(native) > 1, f"{name}: {len(native)} native lines, {len(wasi)} under wasmtime"
for n, w in zip(native, wasi):
    if "counters" in n:
        assert n == w, f"{name}: counters differ: {n} vs {w}"
        continue
    if "panorama" in n:
        pn, pw = n["panorama"], w["panorama"]
        assert pn["frames"] == pw["frames"], f"{name}: panorama frames differ"
        assert max(abs(a - b) for a, b in zip(pn["azimuths_deg"], pw["azimuths_deg"])) <= 1e-3, f"{name}: panorama azimuths differ"
        if "descriptor" in n:
            dn, dw = n["descriptor"], w["descriptor"]
            assert len(dn) == len(dw) > 0 and max(abs(a - b) for a, b in zip(dn, dw)) <= 1e-5, f"{name}: panorama descriptors differ"
        continue
    assert n["frame"] == w["frame"], (n["frame"], w["frame"])
    if "descriptor" in n:
        dn, dw = n["descriptor"], w["descriptor"]
        assert len(dn) == len(dw) > 0 and max(abs(a - b) for a, b in zip(dn, dw)) <= 1e-5, f"{name} frame {n['frame']}: descriptors differ"
    assert [m["entry"] for m in n["top"]] == [m["entry"] for m in w["top"]], f"{name} frame {n['frame']}: matches differ"
    for a, b in zip(n["top"], w["top"]):
        keys = ("sequence", "frame", "x_m", "y_m", "yaw_deg")
        assert [a[k] for k in keys] == [b[k] for k in keys], (a, b)
        assert abs(a["distance"] ** 2 - b["distance"] ** 2) < 1e-5, (a["distance"], b["distance"])
print(f"test-wasi: {name}: {len(native)} lines, the same under wasmtime as native")
PY
}

stream_both() { # name stdin-file args...
  local name=$1 input=$2
  shift 2
  "$native" stream "$@" < "$input" > "$work/$name.native.jsonl"
  mapfile_args "$@"
  wasi "$work/mmplace.cwasm" stream "${guest_args[@]}" < "$input" > "$work/$name.wasi.jsonl"
  compare_jsonl "$work/$name.native.jsonl" "$work/$name.wasi.jsonl" "stream $name"
}

stream_both capture "$fixtures/paper_targets.bin" --radar-config "$fixtures/paper_targets.cfg" --map "$fixtures/map.bin" --top 3 --descriptor
# A radar on a sweeping turntable (simulated here): its cycles stitched into panoramas, the
# same frames, azimuths and panorama descriptors under wasmtime.
"$native" simulate --world parking --turntable --route-length 8 --passes map --out "$work/tt" > /dev/null
stream_both stitch "$work/tt/adc_data.bin" --radar-config "$work/tt/radar.cfg" --stitch --descriptor
python3 -c 'import json, sys; p = [d["panorama"] for d in map(json.loads, open(sys.argv[1])) if "panorama" in d]; assert len(p) >= 2 and all(len(x["frames"]) >= 12 and abs(x["span_deg"] - 180) < 20 for x in p), p' \
  "$work/stitch.native.jsonl"
# The TI demo stream for the same radar, frames written by the bench command's encoder of the
# format, with garbage between them.
"$native" bench pipeline --radar-config "$fixtures/paper_targets.cfg" --write-inputs "$work" --runs 1 --frames 1 --map-entries 1 --json > /dev/null
python3 -c 'import sys; b = open(sys.argv[1], "rb").read(); open(sys.argv[2], "wb").write(b[:120000] + b"U" * 333 + b[120000:320000])' \
  "$work/uart.bin" "$work/uart-garbage.bin"
stream_both uart "$work/uart-garbage.bin" --format uart --radar-config "$fixtures/paper_targets.cfg" --map "$fixtures/map.bin" --descriptor

# heatmap: every frame of the capture as .npy, native and in the module.
mkdir -p "$work/heatmaps-native" "$work/heatmaps-wasi"
"$native" heatmap --capture "$fixtures/paper_targets.bin" --radar-config "$fixtures/paper_targets.cfg" --out "$work/heatmaps-native" 2> /dev/null
wasi "$work/mmplace.cwasm" heatmap --capture fixtures/paper_targets.bin --radar-config fixtures/paper_targets.cfg --out work/heatmaps-wasi 2> /dev/null
python3 - "$work/heatmaps-native" "$work/heatmaps-wasi" <<'PY'
import array, ast, os, sys
def npy(path):
    b = open(path, "rb").read()
    assert b[:6] == b"\x93NUMPY", path
    n = int.from_bytes(b[8:10], "little")
    header = ast.literal_eval(b[10:10 + n].decode())
    assert header["descr"] == "<f4", header
    a = array.array("f")
    a.frombytes(b[10 + n:])
    return header["shape"], a
native_dir, wasi_dir = sys.argv[1:3]
names = sorted(f for f in os.listdir(native_dir) if f.endswith(".npy"))
assert names and names == sorted(f for f in os.listdir(wasi_dir) if f.endswith(".npy")), (names, os.listdir(wasi_dir))
for f in names:
    (sn, a), (sw, b) = npy(os.path.join(native_dir, f)), npy(os.path.join(wasi_dir, f))
    assert sn == sw, (f, sn, sw)
    peak = max(abs(x) for x in a)
    worst = max(abs(x - y) for x, y in zip(a, b))
    assert peak > 0 and worst <= 1e-5 * peak, f"{f}: heatmaps differ by {worst} (peak {peak})"
print(f"test-wasi: heatmap: {len(names)} frames {sn}, the same under wasmtime as native within 1e-5")
PY

# pointcloud: the CFAR detections of every frame, native and in the module (each frame its own
# cloud: the fixture has no odometry).
"$native" pointcloud --capture "$fixtures/paper_targets.bin" --radar-config "$fixtures/paper_targets.cfg" --out "$work/points-native.csv" 2> /dev/null
wasi "$work/mmplace.cwasm" pointcloud --capture fixtures/paper_targets.bin --radar-config fixtures/paper_targets.cfg --out work/points-wasi.csv 2> /dev/null
python3 - "$work/points-native.csv" "$work/points-wasi.csv" <<'PY'
import csv, sys
native, wasi = ([[float(v) for v in r] for r in list(csv.reader(open(f)))[1:]] for f in sys.argv[1:3])
assert native and wasi, f"{len(native)} points native, {len(wasi)} under wasmtime"
# Each point found by the other build in the same frame within 1 mm. The FFTs round differently
# per SIMD backend, so a cell exactly at the CFAR threshold may flip: at most 1 % of points.
def unmatched(a, b):
    return [p for p in a if not any(q[0] == p[0] and abs(q[1] - p[1]) <= 1e-3 and abs(q[2] - p[2]) <= 1e-3 for q in b)]
lost, extra = unmatched(native, wasi), unmatched(wasi, native)
assert len(lost) + len(extra) <= 0.01 * len(native), f"native-only {lost[:5]}, wasmtime-only {extra[:5]}"
print(f"test-wasi: pointcloud: {len(native)} points over {len({r[0] for r in native})} frames, {len(native) - len(lost)} found under wasmtime too")
PY

# index build + query, crossed: a map from either, queried by the other with the map's own frames.
frames=$(grep -c '"frame"' "$work/capture.native.jsonl")
for i in $(seq 0 $((frames - 1))); do echo "frame$i $i $((3 * i)) 0 $((10 * i))"; done > "$work/poses.txt"
build=(index build --capture "$fixtures/paper_targets.bin" --radar-config "$fixtures/paper_targets.cfg" --poses "$work/poses.txt")
query=(query --capture "$fixtures/paper_targets.bin" --radar-config "$fixtures/paper_targets.cfg" --top 2)
"$native" "${build[@]}" --out "$work/map-native.mmpmap" 2> /dev/null
mapfile_args "${build[@]}"
wasi "$work/mmplace.cwasm" "${guest_args[@]}" --out work/map-wasi.mmpmap 2> /dev/null
"$native" "${query[@]}" --map "$work/map-native.mmpmap" > "$work/query.native.jsonl"
"$native" "${query[@]}" --map "$work/map-wasi.mmpmap" > "$work/query.native-on-wasi-map.jsonl"
mapfile_args "${query[@]}"
wasi "$work/mmplace.cwasm" "${guest_args[@]}" --map work/map-native.mmpmap > "$work/query.wasi-on-native-map.jsonl"
wasi "$work/mmplace.cwasm" "${guest_args[@]}" --map work/map-wasi.mmpmap > "$work/query.wasi.jsonl"
compare_jsonl "$work/query.native.jsonl" "$work/query.wasi.jsonl" "index build + query"
python3 - "$work"/query.native-on-wasi-map.jsonl "$work"/query.wasi-on-native-map.jsonl <<'PY'
import json, sys
for path in sys.argv[1:]:
    for line in open(path):
        q = json.loads(line)
        best = q["best"]
        # The frame's own entry and the pose the poses file gave it. (The distance is computed as
        # sqrt(2 - 2 a·b) in f32, which cannot resolve less than ~5e-4; the descriptors' own
        # difference is checked on `stream --descriptor` above.)
        assert best["frame"] == q["frame"], (path, q)
        assert abs(best["x_m"] - 3 * q["frame"]) < 1e-9 and abs(best["yaw_deg"] - 10 * q["frame"]) < 1e-9, (path, q)
        assert best["distance"] < 2e-3, f"{path}: frame {q['frame']}: native and wasm descriptors {best['distance']} apart"
print("test-wasi: a map built natively matches the module's frames to themselves, and the other way round")
PY

# Bad input: an error that says what, or a counted frame; never a trap (exit 134) or a panic.
expect() { # name want-rc stderr-pattern command...
  local name=$1 want=$2 pattern=$3 rc=0
  shift 3
  "$@" > "$work/out" 2> "$work/err" || rc=$?
  if [ "$rc" != "$want" ] || { [ -n "$pattern" ] && ! grep -q -- "$pattern" "$work/err"; } || grep -Eq 'trap|panicked' "$work/err"; then
    echo "test-wasi: $name: exit $rc (want $want), stderr:" >&2; cat "$work/err" >&2; exit 1
  fi
  if [ -n "$pattern" ]; then
    echo "test-wasi: $name: exit $rc, \"$(grep -m1 -- "$pattern" "$work/err" | cut -c1-110)\""
  else
    echo "test-wasi: $name: exit $rc"
  fi
}
expect "wrong --format" 2 "invalid value 'radar'" wasi "$work/mmplace.cwasm" stream --format radar < /dev/null
expect "missing map" 1 "cannot read map work/none.mmpmap" wasi "$work/mmplace.cwasm" stream --map work/none.mmpmap < /dev/null
expect "map outside the preopened directories" 1 "sees only the directories given with --dir" wasi "$work/mmplace.cwasm" stream --map /etc/passwd < /dev/null
printf 'not a map' > "$work/bad.mmpmap"
expect "corrupt map" 1 "work/bad.mmpmap" wasi "$work/mmplace.cwasm" stream --map work/bad.mmpmap < /dev/null
head -c 100000 /dev/urandom | tr -d '\002' > "$work/garbage.bin"
garbage_bytes=$(stat -c %s "$work/garbage.bin")
expect "garbage on the UART" 0 "" wasi "$work/mmplace.cwasm" stream --format uart --radar-config fixtures/paper_targets.cfg < "$work/garbage.bin"
python3 -c 'import json,sys; c = json.loads(open(sys.argv[1]).read().splitlines()[-1])["counters"]; assert c["frames"] == 0 and c["dropped_bytes"] == int(sys.argv[2]), c' "$work/out" "$garbage_bytes"
capture_bytes=$(stat -c %s "$fixtures/paper_targets.bin")
head -c $((capture_bytes - 1000)) "$fixtures/paper_targets.bin" > "$work/truncated.bin"
expect "truncated capture" 0 "" wasi "$work/mmplace.cwasm" stream --radar-config fixtures/paper_targets.cfg < "$work/truncated.bin"
python3 -c '
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
c, frames = lines[-1]["counters"], int(sys.argv[2])
frame_bytes = int(sys.argv[3]) // frames
assert len(lines) == frames and c["frames"] == frames - 1 and c["trailing_bytes"] == frame_bytes - 1000, c
' "$work/out" "$frames" "$capture_bytes"
expect "empty stdin" 0 "" wasi "$work/mmplace.cwasm" stream < /dev/null
grep -q '"frames":0' "$work/out"
# A reader that goes away (as `head` does) ends the stream with an error, natively and in the module.
closed_pipe() {
  # (Called by expect, so a failing pipeline does not stop the script; the module's status counts.)
  python3 scripts/uart-stream.py "$work/uart.bin" --frames 2000 2> /dev/null | "$@" | head -n 1 > /dev/null
  local status=("${PIPESTATUS[@]}")
  return "${status[1]}"
}
expect "closed stdout (native)" 1 "writing to stdout" closed_pipe "$native" stream --format uart --radar-config "$fixtures/paper_targets.cfg"
expect "closed stdout" 1 "writing to stdout" closed_pipe wasi "$work/mmplace.cwasm" stream --format uart --radar-config fixtures/paper_targets.cfg

# An endless stream through a pipe: memory after 10 000 frames is what it was after 1 000.
endless() { # frames
  python3 scripts/uart-stream.py "$work/uart.bin" --frames "$1" --garbage-every 7 --truncate-every 500 2> "$work/expected-$1.json" |
    wasi --report "$work/report-$1.json" "$work/mmplace.cwasm" stream --format uart --radar-config fixtures/paper_targets.cfg --map fixtures/map.bin > "$work/endless-$1.jsonl"
}
endless 1000
endless 10000
python3 - "$work" <<'PY'
import json, sys
work = sys.argv[1]
memory = {}
for n in (1000, 10000):
    expected = json.load(open(f"{work}/expected-{n}.json"))
    lines = open(f"{work}/endless-{n}.jsonl").read().splitlines()
    c = json.loads(lines[-1])["counters"]
    assert c["frames"] == expected["frames"] == len(lines) - 1, (n, c, expected)
    assert c["frame_number_gaps"] == expected["frame_number_gaps"], (n, c, expected)
    assert c["damaged_frames"] == expected["cut_frames"] > 0, (n, c, expected)
    assert c["dropped_bytes"] >= expected["garbage_bytes"], (n, c, expected)
    report = json.load(open(f"{work}/report-{n}.json"))
    memory[n] = report["memory_bytes"]
    print(f"test-wasi: endless stream: {n} frames sent, {c['frames']} whole, {c['resyncs']} resyncs, "
          f"{c['frame_number_gaps']} frame-number gaps; linear memory {memory[n] / 2**20:.1f} MiB, "
          f"{report['run_s']:.1f} s")
assert memory[10000] <= memory[1000], f"memory grew from {memory[1000]} to {memory[10000]} bytes"
PY

# The pure crates' own tests, built for wasm32-wasip1 (optimised, with the module's flags and
# target directory) and run under wasmtime.
CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS="$CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS -C target-feature=+relaxed-simd" \
CARGO_TARGET_WASM32_WASIP1_RUNNER="$PWD/scripts/wasi-test-runner.sh" \
  cargo test --locked --profile wasm --target wasm32-wasip1 --target-dir "$CARGO_TARGET_DIR/relaxed-simd" \
  -p mmplace-core -p mmplace-baselines -p mmplace-index -p mmplace
# The encoder's fused conv kernel as the browser runs it (4-lane, relaxed SIMD) against a naive
# convolution and against tract's unrewritten plan of whole encoders.
CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS="$CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS -C target-feature=+relaxed-simd" \
CARGO_TARGET_WASM32_WASIP1_RUNNER="$PWD/scripts/wasi-test-runner.sh" \
  cargo test --locked --profile wasm --target wasm32-wasip1 --target-dir "$CARGO_TARGET_DIR/relaxed-simd" \
  -p mmplace-model --test conv_pool
echo "test-wasi: all passed"
