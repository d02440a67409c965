//! BLE: the payload decoder on recorded GATT payloads, sensor kinds in the
//! places file, the allow-list, and `rover ble` (no adapter here or in CI:
//! its message is tested; `--sim` runs the commands end to end).
//!
//! The fixtures, byte by byte (docs/ble.md has the layouts):
//!
//! - `PUMP_1`, kind `rover-vib-v1` (one GATT read): `01` version, `00`
//!   flags, `0600` 6 samples, `e8030000` 1000 mHz = 1 Hz, then six i16 in
//!   0.01 mm/s: 210 230 220 260 240 250 → 2.1 2.3 2.2 2.6 2.4 2.5 mm/s
//!   velocity RMS (the simulated pump-1's series).
//! - `ACCEL_NOTIFICATIONS`, kind `acme-a3` below (notify, f32): three
//!   notifications `a55a 0400 800c` (magic, 4 samples, 3200 Hz) + `0000003f
//!   000080bf` (0.5, −1.0) + `0000a03f 00000000` (1.25, 0.0) g.

mod common;
use common::*;
use rover::ble::kind::{self, Assembly, decode, decode_hex};
use rover::ble::{Directory, SensorKind, refusal, split_listed};
use rover::places::Places;
use rover::robot::BleAdvert;

const PUMP_1: &str = "01 00 0600 e8030000 d200 e600 dc00 0401 f000 fa00";
const ACCEL_NOTIFICATIONS: [&str; 3] = ["a55a 0400 800c", "0000003f 000080bf", "0000a03f 00000000"];

const PLACES: &str = r#"
sensors:
  - { id: pump-1, ble_address: "C4:7C:8D:6A:12:01", x_m: 7.95, y_m: 1.4 }
  - { id: fan-1, ble_address: "C4:7C:8D:6A:12:09", x_m: 2, y_m: 2, kind: acme-a3 }
inventory:
  - { ble_address: "C4:7C:8D:6A:12:05", id: pump-2 }
sensor_kinds:
  acme-a3:
    service_uuid: "0000a000-0000-1000-8000-00805f9b34fb"
    characteristic_uuid: "0000a001-0000-1000-8000-00805f9b34fb"
    access: notify
    quantity: acceleration
    unit: g
    sample: f32le
    magic_hex: "a55a"
    header_bytes: 6
    count_field: { offset: 2, type: u16le }
    sample_rate_field: { offset: 4, type: u16le }
    max_payload_bytes: 4096
"#;

fn hex(s: &str) -> Vec<u8> {
    decode_hex(s).expect("fixture hex")
}

fn places(name: &str, text: &str) -> Result<Places, String> {
    let dir = temp_dir(name);
    let path = dir.join("m.places.yaml");
    std::fs::write(&path, text).unwrap();
    Places::load(&path).map_err(|d| d.message.clone())
}

#[test]
fn the_default_layout_decodes_the_recorded_pump_payload() {
    let d = decode(&SensorKind::default_kind(), &hex(PUMP_1)).unwrap();
    assert_eq!(d.sample_rate_hz, 1.0);
    assert_eq!(d.values, [2.1, 2.3, 2.2, 2.6, 2.4, 2.5]);
}

#[test]
fn a_second_kind_from_the_places_file_joins_its_notifications() {
    let p = places("ble-kinds", PLACES).unwrap();
    let dir = Directory::from_places(&p);
    let fan = dir.lookup("c4:7c:8d:6a:12:09").unwrap();
    assert_eq!(
        (fan.kind_name.as_str(), fan.id.as_deref()),
        ("acme-a3", Some("fan-1"))
    );
    assert_eq!(
        dir.lookup("C4:7C:8D:6A:12:05").unwrap().kind_name,
        kind::DEFAULT_KIND
    );
    let mut a = Assembly::default();
    let mut whole = None;
    for n in ACCEL_NOTIFICATIONS {
        whole = a.push(&fan.kind, &hex(n)).unwrap();
    }
    let raw = whole.expect("whole after the third notification");
    let r = rover::ble::reading(fan, -61.0, raw.clone()).unwrap();
    assert_eq!(
        (r.quantity.as_str(), r.unit.as_str()),
        ("acceleration", "g")
    );
    assert_eq!(r.sample_rate_hz, 3200.0);
    assert_eq!(r.values, [0.5, -1.0, 1.25, 0.0]);
    assert_eq!(r.raw, Some(raw));
    // The raw payload survives JSON as hex.
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["raw"], "a55a0400800c0000003f000080bf0000a03f00000000");
    let back: rover::robot::BleReading = serde_json::from_value(json).unwrap();
    assert_eq!(back, r);
}

#[test]
fn bad_payloads_are_clear_errors() {
    let k = SensorKind::default_kind();
    let good = hex(PUMP_1);
    let cases: [(Vec<u8>, &str); 6] = [
        (good[..5].to_vec(), "shorter than its 8-byte header"),
        (
            good[..good.len() - 1].to_vec(),
            "declares 6 samples (12 bytes) but carries 11",
        ),
        (
            [&good[..], &[0, 0]].concat(),
            "declares 6 samples (12 bytes) but carries 14",
        ),
        (
            [&[2u8][..], &good[1..]].concat(),
            "starts with 02, not this kind's 01",
        ),
        (hex("01 00 0000 e8030000"), "no samples"),
        (vec![1; 513], "over the kind's maximum of 512"),
    ];
    for (bytes, want) in cases {
        let e = decode(&k, &bytes).unwrap_err();
        assert!(e.contains(want), "{e} (wanted {want})");
    }
    let zero_rate = hex("01 00 0100 00000000 d200");
    assert!(
        decode(&k, &zero_rate)
            .unwrap_err()
            .contains("sample rate of 0 Hz")
    );
    let p = places("ble-nan", PLACES).unwrap();
    let fan = Directory::from_places(&p)
        .lookup("C4:7C:8D:6A:12:09")
        .unwrap()
        .clone();
    let nan = hex("a55a 0100 800c 0000c07f");
    assert!(
        decode(&fan.kind, &nan)
            .unwrap_err()
            .contains("not a finite number")
    );
    // A count that would make rover buffer past the kind's maximum.
    let mut a = Assembly::default();
    assert!(
        a.push(&fan.kind, &hex("a55a ffff 800c"))
            .unwrap_err()
            .contains("maximum")
    );
}

#[test]
fn the_places_file_refuses_bad_kinds() {
    let unknown = PLACES.replace("kind: acme-a3", "kind: acme-a4");
    assert!(
        places("ble-k1", &unknown)
            .unwrap_err()
            .contains("`acme-a4`, which `sensor_kinds` does not define")
    );
    let bad_uuid = PLACES.replace("0000a001-0000-1000-8000-00805f9b34fb", "a001");
    assert!(
        places("ble-k2", &bad_uuid)
            .unwrap_err()
            .contains("not a UUID")
    );
    let builtin = PLACES
        .replace("  acme-a3:\n", "  rover-vib-v1:\n")
        .replace("kind: acme-a3", "kind: rover-vib-v1");
    assert!(places("ble-k3", &builtin).unwrap_err().contains("built-in"));
    let no_count = PLACES.replace("    count_field: { offset: 2, type: u16le }\n", "");
    assert!(
        places("ble-k4", &no_count)
            .unwrap_err()
            .contains("count_field")
    );
    let outside = PLACES.replace("offset: 4, type: u16le", "offset: 5, type: u16le");
    assert!(
        places("ble-k5", &outside)
            .unwrap_err()
            .contains("does not fit the 6-byte header")
    );
}

#[test]
fn only_bundle_addresses_pass_the_allow_list() {
    let p = places("ble-allow", PLACES).unwrap();
    let dir = Directory::from_places(&p);
    let heard = [
        "C4:7C:8D:6A:12:01",
        "DE:AD:BE:EF:00:01",
        "c4:7c:8d:6a:12:05",
        "C4:7C:8D:6A:12:02",
    ]
    .map(|a| BleAdvert {
        address: a.into(),
        rssi_dbm: -60.0,
    });
    let (listed, unlisted) = split_listed(heard.to_vec(), &dir);
    let names = |v: Vec<BleAdvert>| v.into_iter().map(|a| a.address).collect::<Vec<_>>();
    assert_eq!(names(listed), ["C4:7C:8D:6A:12:01", "c4:7c:8d:6a:12:05"]);
    assert_eq!(names(unlisted), ["DE:AD:BE:EF:00:01", "C4:7C:8D:6A:12:02"]);
    assert!(refusal(&dir, "DE:AD:BE:EF:00:01").is_some());
    assert!(refusal(&dir, "C4:7C:8D:6A:12:09").is_none());
}

#[test]
fn without_an_adapter_the_commands_say_so_and_exit_2() {
    // Neither this machine nor CI has a D-Bus system bus or an adapter; a
    // technician's robot would have both.
    let r = rover(&["ble", "scan", "--seconds", "0"]);
    assert_eq!(r.code, 2, "{}{}", r.stdout, r.stderr);
    assert!(r.stderr.contains("no BLE adapter"), "{}", r.stderr);
    assert!(r.stderr.contains("--sim WORLD"), "{}", r.stderr);
    let r = rover(&[
        "ble",
        "read",
        "C4:7C:8D:6A:12:01",
        "--map",
        "maps/plant.yaml",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("no BLE adapter"), "{}", r.stderr);
}

#[test]
fn reading_an_address_the_bundle_does_not_list_is_refused() {
    let r = rover(&[
        "ble",
        "read",
        "DE:AD:BE:EF:00:01",
        "--map",
        "maps/plant.yaml",
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("not a sensor the map bundle lists"),
        "{}",
        r.stderr
    );
    let r = rover(&["ble", "read", "DE:AD:BE:EF:00:01"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    let r = rover(&["ble", "read", "pump-1", "--map", "maps/plant.yaml"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("not a BLE address"), "{}", r.stderr);
    let r = rover(&["ble", "scan", "--seconds", "-1"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
}

#[test]
fn the_commands_run_on_the_simulators_radio() {
    let world = "maps/plant.world.yaml";
    let r = rover(&["ble", "scan", "--sim", world, "--pose", "7.0,1.4"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("C4:7C:8D:6A:12:01"), "{}", r.stdout);
    assert!(
        r.stdout.contains("pump-1 (kind rover-vib-v1)"),
        "{}",
        r.stdout
    );
    // pump-2 is only in the inventory: listed, without a place.
    let r = rover(&[
        "ble",
        "read",
        "C4:7C:8D:6A:12:01",
        "--sim",
        world,
        "--pose",
        "7.0,1.4",
        "--json",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(
        v["values"],
        serde_json::json!([2.1, 2.3, 2.2, 2.6, 2.4, 2.5])
    );
    assert_eq!(v["raw"], PUMP_1.replace(' ', ""));
    let r = rover(&[
        "ble",
        "read",
        "C4:7C:8D:6A:12:04",
        "--sim",
        world,
        "--pose",
        "1,0.8",
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("out of range"), "{}", r.stderr);
    let r = rover(&["ble", "scan", "--pose", "1,1"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
}
