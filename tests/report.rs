//! `rover report`, `rover render` and `rover check --png` end to end: the
//! report of a simulated run loaded in a real headless browser (Debian's
//! `chromium`, installed by `scripts/setup`), the interrupted step a
//! Ctrl-C leaves, and the bad inputs that must leave no file behind.

mod common;

use common::{report, rover, run_dir, temp_dir};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// Chromium headless, with its log on stderr: console messages (errors,
/// uncaught exceptions) are the `:CONSOLE` lines.
fn chromium(args: &[&str]) -> (String, String) {
    let out = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .args(args)
        .output()
        .expect("chromium runs (Debian's `chromium` package; scripts/setup installs it)");
    assert!(out.status.success(), "chromium failed: {out:?}");
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {}", c as char),
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::new();
    for chunk in bytes.chunks(4) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &c)| n | (u32::from(val(c)) << (18 - 6 * i)));
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    out
}

/// Width and height of PNG bytes, decoded.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("a size")];
    let info = reader.next_frame(&mut buf).expect("the PNG decodes");
    (info.width, info.height)
}

#[test]
fn report_loads_in_chromium_with_the_map_and_every_reading() {
    let tmp = temp_dir("report-chromium");
    let store = tmp.join("readings.sqlite");
    let (out, store_s) = (tmp.join("runs"), store.display().to_string());
    let r = rover(&[
        "exec",
        "missions/known-sensors.mis",
        "--out",
        out.to_str().unwrap(),
        "--store",
        &store_s,
    ]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    let run = run_dir(&out);
    let rep = report(&run);
    let readings = rep["readings"].as_array().unwrap();
    assert!(!readings.is_empty());
    let r = rover(&["report", run.to_str().unwrap(), "--store", &store_s]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let page = run.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // Self-contained: nothing to fetch, no scripts.
    for no in ["http://", "https://", "<script", "<link"] {
        assert!(!html.contains(no), "the page has {no}");
    }

    let url = format!("file://{}", page.display());
    let (dom, log) = chromium(&["--dump-dom", &url]);
    let console: Vec<&str> = log.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:#?}");
    // The map picture: a data: URI the browser got and that decodes.
    let map = dom
        .split("<figure class=\"map\">")
        .nth(1)
        .expect("the map figure in the rendered page");
    let b64 = map
        .split("src=\"data:image/png;base64,")
        .nth(1)
        .and_then(|s| s.split('"').next())
        .expect("the map image is a data: URI");
    let (w, h) = png_size(&base64_decode(b64));
    assert!(w > 400 && h > 400, "map picture {w}×{h}");
    // Every reading of the run, one row each, with its sensor and address.
    let rows: Vec<&str> = dom.split("<tr class=\"reading\">").skip(1).collect();
    assert_eq!(rows.len(), readings.len(), "reading rows");
    for (row, reading) in rows.iter().zip(readings) {
        let sensor = reading["sensor"].as_str().unwrap();
        let address = reading["address"].as_str().unwrap();
        let row = row.split("</tr>").next().unwrap();
        assert!(row.contains(sensor) && row.contains(address), "{row}");
    }
    // Trend plots from the store and both tracking plots.
    assert_eq!(
        dom.matches("<figure class=\"trend\">").count(),
        readings.len()
    );
    assert_eq!(dom.matches("<figure class=\"plot\">").count(), 2);

    let shot = tmp.join("shot.png");
    let arg = format!("--screenshot={}", shot.display());
    chromium(&[&arg, "--window-size=1280,2000", "--hide-scrollbars", &url]);
    assert_eq!(png_size(&std::fs::read(&shot).unwrap()), (1280, 2000));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_step_running_at_ctrl_c_is_interrupted_with_its_distance_and_runs_again_on_resume() {
    let tmp = temp_dir("report-interrupted");
    let out = tmp.join("runs");
    let store = tmp.join("readings.sqlite").display().to_string();
    let child = Command::new(env!("CARGO_BIN_EXE_rover"))
        .args(["exec", "--realtime", "missions/route.mis", "--out"])
        .arg(&out)
        .args(["--store", &store])
        .current_dir(common::root())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(4));
    // SAFETY: a signal to our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let done = child.wait_with_output().unwrap();
    assert_eq!(done.status.code(), Some(1));
    let run = run_dir(&out);
    let rep = report(&run);
    assert_eq!(rep["outcome"], "interrupted");
    let first = &rep["steps"][0];
    assert_eq!(first["status"], "interrupted", "{first}");
    let d = first["progress"]["distance_m"].as_f64().unwrap();
    let t = first["progress"]["time_s"].as_f64().unwrap();
    assert!((1.0..6.0).contains(&d), "{first}");
    assert!((2.0..6.0).contains(&t), "{first}");
    assert_eq!(rep["steps"][1]["status"], "not_started");

    let r = rover(&["report", run.to_str().unwrap(), "--store", &store]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(
        html.contains(&format!("{d:.1} m in")),
        "the page shows the distance"
    );

    // Not finished: the resumed run drives it again.
    let r = rover(&["exec", "--resume", run.to_str().unwrap(), "--store", &store]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    let rep = report(&run);
    assert_eq!(rep["steps"][0]["status"], "done");
    assert_eq!(rep["steps"][0]["runs"], 1, "ran again, in the resumed run");
    let _ = std::fs::remove_dir_all(&tmp);
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn bad_inputs_name_the_file_and_leave_nothing_behind() {
    let tmp = temp_dir("report-bad");
    // A run folder without a report.
    let empty = tmp.join("not-a-run");
    std::fs::create_dir(&empty).unwrap();
    let r = rover(&["report", empty.to_str().unwrap()]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("not-a-run/report.json"), "{}", r.stderr);
    assert!(files_in(&empty).is_empty(), "{:?}", files_in(&empty));
    // A report that is not one: invalid input.
    let torn = tmp.join("torn-run");
    std::fs::create_dir(&torn).unwrap();
    std::fs::write(torn.join("report.json"), "{\"mission\": \"x\", ").unwrap();
    let r = rover(&["report", torn.to_str().unwrap()]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("torn-run/report.json"), "{}", r.stderr);
    assert_eq!(files_in(&torn), ["report.json"]);

    // A mission for another map.
    let png = tmp.join("other.png");
    let r = rover(&[
        "render",
        "maps/plant.yaml",
        "--mission",
        "missions/plant-b.mis",
        "--png",
        png.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("missions/plant-b.mis") && r.stderr.contains("plant-b.yaml"),
        "{}",
        r.stderr
    );

    // Unwritable output paths: below a file.
    let file = tmp.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let below = file.join("out.png");
    let r = rover(&[
        "render",
        "maps/plant.yaml",
        "--png",
        below.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("a-file/out.png"), "{}", r.stderr);
    let r = rover(&[
        "check",
        "missions/plant.mis",
        "--png",
        below.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_eq!(files_in(&tmp), ["a-file", "not-a-run", "torn-run"]);

    // And the good case writes the picture.
    let good = tmp.join("plant.png");
    let r = rover(&[
        "check",
        "missions/plant.mis",
        "--png",
        good.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(png_size(&std::fs::read(&good).unwrap()).0 > 400);
    let _ = std::fs::remove_dir_all(&tmp);
}
