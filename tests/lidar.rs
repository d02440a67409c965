//! `rover lidar decode` on a real URG-04LX capture, and on captures
//! corrupted in the ways a serial line corrupts them.

mod common;
use common::*;
use std::path::PathBuf;

const CAPTURE: &str = "hokuyo_urg04lx/scip2_GD0044072501_urg04lx-ug01_H1620274.bin";
const DECODED: &str = "hokuyo_urg04lx/scip2_GD0044072501_urg04lx-ug01_H1620274.decoded.csv";

fn capture() -> Vec<u8> {
    std::fs::read(test_data().join(CAPTURE)).unwrap()
}

/// Write `bytes` to a file of its own and decode it.
fn decode(name: &str, bytes: &[u8], csv: bool) -> Run {
    let dir = temp_dir(&format!("lidar-{name}"));
    let file: PathBuf = dir.join(name);
    std::fs::write(&file, bytes).unwrap();
    let path = file.to_str().unwrap();
    if csv {
        rover(&["lidar", "decode", path, "--csv"])
    } else {
        rover(&["lidar", "decode", path])
    }
}

#[test]
fn the_real_capture_decodes_to_the_reference_csv_byte_for_byte() {
    let path = test_data().join(CAPTURE);
    let r = rover(&["lidar", "decode", path.to_str().unwrap(), "--csv"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let want = std::fs::read_to_string(test_data().join(DECODED)).unwrap();
    assert!(r.stdout == want, "the CSV differs from {DECODED}");
}

#[test]
fn the_summary_names_command_status_steps_and_ranges() {
    let path = test_data().join(CAPTURE);
    let r = rover(&["lidar", "decode", path.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("1 reply, 1 scan"), "{}", r.stdout);
    assert!(
        r.stdout.contains("GD0044072501  status 00 (ok)"),
        "{}",
        r.stdout
    );
    assert!(r.stdout.contains("steps 44..=725"), "{}", r.stdout);
    assert!(r.stdout.contains("682 readings"), "{}", r.stdout);
}

#[test]
fn concatenated_replies_all_decode() {
    let mut two = capture();
    two.extend(capture());
    let r = decode("two.bin", &two, true);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.stdout.lines().count(), 1 + 2 * 682);
    let r = decode("two.bin", &two, false);
    assert!(r.stdout.contains("2 replies, 2 scans"), "{}", r.stdout);
    assert!(r.stdout.contains("byte 2134: GD0044072501"), "{}", r.stdout);
}

#[test]
fn a_flipped_byte_is_a_checksum_error_naming_its_line() {
    let mut bytes = capture();
    // Byte 0x30 is in the first data block, the capture's fourth line.
    bytes[0x30] ^= 0x01;
    let r = decode("flipped.bin", &bytes, true);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("flipped.bin"), "{}", r.stderr);
    assert!(r.stderr.contains("line 4"), "{}", r.stderr);
    assert!(r.stderr.contains("checksum"), "{}", r.stderr);
    assert!(r.stdout.is_empty());
}

#[test]
fn a_truncated_capture_is_refused_with_where_it_ends() {
    let bytes = capture();
    let r = decode("cut.bin", &bytes[..1000], false);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("cut.bin"), "{}", r.stderr);
    assert!(r.stderr.contains("truncated"), "{}", r.stderr);
    assert!(r.stderr.contains("byte 1000"), "{}", r.stderr);
}

#[test]
fn garbage_is_refused_not_a_panic() {
    let garbage: Vec<u8> = (0..3000u32).map(|i| (i * 7919 % 251) as u8).collect();
    let r = decode("garbage.bin", &garbage, false);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("garbage.bin: line 1"), "{}", r.stderr);
    let r = decode("empty.bin", b"", false);
    assert_eq!(r.code, 1);
    let mut tail = capture();
    tail.extend_from_slice(b"\x00\x01");
    let r = decode("tail.bin", &tail, false);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("byte 2134"), "{}", r.stderr);
}

#[test]
fn a_missing_capture_is_an_io_error() {
    let r = rover(&["lidar", "decode", "tests/data/nope.bin"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("nope.bin"), "{}", r.stderr);
}
