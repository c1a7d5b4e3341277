//! `mmplace stream`: a capture on stdin gives, per frame, the matches `mmplace query` gives for
//! the same file, then the stream's counters; a UART stream with garbage resynchronises; bad
//! arguments are refused with a message.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{fixture, mmplace, ok};
use std::io::Write;
use std::process::{Command, Stdio};

fn stream(args: &[&str], stdin: &[u8]) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmplace"))
        .arg("stream")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A command that refuses its arguments exits before reading: a broken pipe is its answer.
    let _ = child.stdin.take().unwrap().write_all(stdin);
    child.wait_with_output().unwrap()
}

fn lines(o: &std::process::Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn a_capture_on_stdin_matches_as_query_does_and_ends_with_counters() {
    let (cfg, bin, map) =
        (fixture("browser/paper_targets.cfg"), fixture("browser/paper_targets.bin"), fixture("browser/map.bin"));
    let (cfg, bin, map) = (cfg.to_str().unwrap(), bin.to_str().unwrap(), map.to_str().unwrap());
    let capture = std::fs::read(bin).unwrap();
    let o = stream(&["--radar-config", cfg, "--map", map, "--top", "3"], &capture);
    ok(&o);
    let got = lines(&o);
    let q = mmplace(&["query", "--map", map, "--capture", bin, "--radar-config", cfg, "--top", "3"]);
    ok(&q);
    let want = lines(&q);
    assert_eq!(got.len(), want.len() + 1, "one line per frame, then the counters");
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(g["frame"], w["frame"]);
        let entries =
            |v: &serde_json::Value| v["top"].as_array().unwrap().iter().map(|m| m["entry"].clone()).collect::<Vec<_>>();
        assert_eq!(entries(g), entries(w));
        for (a, b) in g["top"].as_array().unwrap().iter().zip(w["top"].as_array().unwrap()) {
            let (a, b) = (a["distance"].as_f64().unwrap(), b["distance"].as_f64().unwrap());
            assert!((a * a - b * b).abs() < 1e-5, "distance {a} vs {b}");
        }
        let latency = &g["latency_ms"];
        assert!(
            latency["encoder"].as_f64().unwrap() > 0.0
                && latency["total"].as_f64().unwrap() >= latency["encoder"].as_f64().unwrap()
        );
    }
    let end = got.last().unwrap();
    assert_eq!(end["counters"]["frames"], 3);
    assert_eq!(end["counters"]["bytes"], capture.len());
    assert_eq!(end["failed_frames"], 0);
    // A truncated last frame is counted as trailing bytes, not invented.
    let o = stream(&["--radar-config", cfg, "--map", map], &capture[..capture.len() - 1000]);
    ok(&o);
    let got = lines(&o);
    assert_eq!(got.len(), 3);
    assert_eq!(got[2]["counters"]["trailing_bytes"], 65536 - 1000);
}

/// A TI out-of-box demo UART frame written from the format (header of 40 bytes: magic, version,
/// totalPacketLen, platform, frame number, CPU cycles, objects, TLV count, subframe; TLV 4 of
/// int16 imaginary/real per range bin × virtual antenna; zero padding to a multiple of 32).
fn uart_frame(number: u32, seed: u32, range_bins: usize, antennas: usize) -> Vec<u8> {
    let mut state = seed;
    let payload: Vec<u8> = (0..range_bins * antennas * 2)
        .flat_map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (((state >> 16) as i16) / 8).to_le_bytes()
        })
        .collect();
    let total = (40 + 8 + payload.len()).div_ceil(32) * 32;
    let mut out = vec![2, 1, 4, 3, 6, 5, 8, 7];
    for v in [0x0305_0004, total as u32, 0xA1642, number, 1000 * number, 0, 1, 0] {
        out.extend_from_slice(&u32::to_le_bytes(v));
    }
    out.extend_from_slice(&4u32.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&payload);
    out.resize(total, 0);
    out
}

#[test]
fn a_uart_stream_with_garbage_resynchronises_and_counts_it() {
    // The sample radar (1024 range bins, 2 TX × 4 RX): frames 1, 2, 4 with 50 garbage bytes
    // between the first two; the last frame is handed out at the end of input.
    let cfg = fixture("browser/paper_targets.cfg");
    let mut bytes = uart_frame(1, 11, 1024, 8);
    bytes.extend_from_slice(&[0x55; 50]);
    bytes.extend(uart_frame(2, 12, 1024, 8));
    bytes.extend(uart_frame(4, 11, 1024, 8));
    let o = stream(&["--format", "uart", "--radar-config", cfg.to_str().unwrap()], &bytes);
    ok(&o);
    let got = lines(&o);
    assert_eq!(got.iter().map(|l| l["frame"].clone()).collect::<Vec<_>>()[..3], [1, 2, 4].map(serde_json::Value::from));
    assert!(got[0]["best"].is_null(), "no map, no matches");
    let c = &got[3]["counters"];
    assert_eq!(
        (c["frames"].clone(), c["resyncs"].clone(), c["dropped_bytes"].clone()),
        (3.into(), 1.into(), 50.into())
    );
    assert_eq!((c["frame_number_gaps"].clone(), c["damaged_frames"].clone()), (1.into(), 0.into()));
    // Garbage only: no frame, the bytes counted as dropped, no error.
    let o = stream(&["--format", "uart", "--radar-config", cfg.to_str().unwrap()], &[0xAB; 5000]);
    ok(&o);
    let got = lines(&o);
    assert_eq!(got.len(), 1);
    assert_eq!(got[0]["counters"]["frames"], 0);
}

#[test]
fn a_wrong_format_is_refused_with_the_choices() {
    let o = stream(&["--format", "serial"], b"");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("capture") && err.contains("uart"), "{err}");
}

#[test]
fn descriptors_on_the_line_are_the_ones_the_map_search_measured() {
    // A map of the capture's own frames; streamed again with --descriptor, every distance the
    // search reports must be the plain Euclidean distance between the frames' descriptors.
    let (cfg, bin) = (fixture("browser/paper_targets.cfg"), fixture("browser/paper_targets.bin"));
    let (cfg, bin) = (cfg.to_str().unwrap(), bin.to_str().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let poses = dir.path().join("poses.txt");
    std::fs::write(&poses, "f0 0 0 0 0\nf1 1 3 0 10\nf2 2 6 0 20\n").unwrap();
    let map = dir.path().join("own.mmpmap");
    ok(&mmplace(&[
        "index",
        "build",
        "--capture",
        bin,
        "--radar-config",
        cfg,
        "--poses",
        poses.to_str().unwrap(),
        "--out",
        map.to_str().unwrap(),
    ]));
    let capture = std::fs::read(bin).unwrap();
    let o = stream(&["--radar-config", cfg, "--map", map.to_str().unwrap(), "--top", "3", "--descriptor"], &capture);
    ok(&o);
    let got = lines(&o);
    let descriptors: Vec<Vec<f64>> = got[..3]
        .iter()
        .map(|l| l["descriptor"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect())
        .collect();
    for (i, line) in got[..3].iter().enumerate() {
        assert!(descriptors[i].len() >= 16 && descriptors[i] != descriptors[(i + 1) % 3]);
        assert_eq!(line["best"]["frame"], i, "each frame finds itself first");
        for m in line["top"].as_array().unwrap() {
            let j = m["frame"].as_u64().unwrap() as usize;
            let naive: f64 =
                descriptors[i].iter().zip(&descriptors[j]).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
            let reported = m["distance"].as_f64().unwrap();
            // The search's sqrt(|q|² + |x|² − 2 q·x) in f32 resolves no better than ~5e-4.
            assert!(
                (naive - reported).abs() < 1e-3,
                "frame {i} to {j}: {reported} reported, {naive} from the descriptors"
            );
        }
    }
    // Without the flag there is no descriptor on the line.
    let o = stream(&["--radar-config", cfg], &capture);
    assert!(lines(&o)[0].get("descriptor").is_none());
}
