//! `rover vision dataset`: a tiny simulated set has crops, a manifest and
//! per-frame sensor lists, with sensors and other blue things both; `--from`
//! labels blobs by YOLO boxes; bad labels name the file and line.

mod common;
use common::*;

fn lines(path: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_tiny_simulated_set_has_positives_and_negatives() {
    let dir = temp_dir("dataset-sim");
    let out = dir.join("set");
    let args = ["vision", "dataset", "--out", out.to_str().unwrap()];
    let run = rover(
        &[
            &args[..],
            &[
                "--worlds",
                "2",
                "--frames-per-world",
                "3",
                "--seed",
                "1",
                "--cutouts",
                "1",
            ],
        ]
        .concat(),
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let crops = lines(&out.join("manifest.jsonl"));
    let frames = lines(&out.join("frames.jsonl"));
    assert_eq!(frames.len(), 6);
    assert!(crops.iter().any(|c| c["label"] == 1), "no positive");
    assert!(crops.iter().any(|c| c["label"] == 0), "no negative");
    for c in &crops {
        let img = image::open(out.join(c["crop"].as_str().unwrap())).unwrap();
        assert_eq!((img.width(), img.height()), (64, 64));
        assert_eq!(c["split"], "train");
        assert_eq!(c["box_px"].as_array().unwrap().len(), 4);
    }
    // A positive crop is the one its sensor's frame line points at.
    let matched = frames
        .iter()
        .flat_map(|f| f["sensors"].as_array().unwrap().clone())
        .filter_map(|s| s["crop_index"].as_u64())
        .collect::<Vec<_>>();
    assert!(matched.iter().all(|&i| crops[i as usize]["label"] == 1));
    assert!(out.join("cutouts/0000.png").is_file());
    // Deterministic for a seed.
    let again = dir.join("again");
    let run = rover(&[
        "vision",
        "dataset",
        "--out",
        again.to_str().unwrap(),
        "--worlds",
        "2",
        "--frames-per-world",
        "3",
        "--seed",
        "1",
    ]);
    assert_eq!(run.code, 0);
    assert_eq!(
        std::fs::read(out.join("manifest.jsonl")).unwrap(),
        std::fs::read(again.join("manifest.jsonl")).unwrap()
    );
}

/// A grey photo with two blue squares: the first is labelled a sensor.
fn photo(dir: &std::path::Path, label: &str) {
    let mut img = image::RgbImage::from_pixel(200, 100, image::Rgb([150, 150, 150]));
    for (x0, y0) in [(20, 20), (140, 40)] {
        for y in y0..y0 + 20 {
            for x in x0..x0 + 20 {
                img.put_pixel(x, y, image::Rgb([30, 80, 220]));
            }
        }
    }
    img.save(dir.join("shot.png")).unwrap();
    std::fs::write(dir.join("shot.txt"), label).unwrap();
}

#[test]
fn from_photos_labels_blobs_by_their_yolo_boxes() {
    let dir = temp_dir("dataset-from");
    photo(&dir, "0 0.15 0.3 0.1 0.2\n");
    let out = dir.join("set");
    let run = rover(&[
        "vision",
        "dataset",
        "--from",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--split",
        "val",
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let crops = lines(&out.join("manifest.jsonl"));
    assert_eq!(crops.len(), 2);
    let labels: Vec<_> = crops
        .iter()
        .map(|c| {
            (
                c["label"].as_u64().unwrap(),
                c["kind"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert!(
        labels.contains(&(1, "sensor".into())) && labels.contains(&(0, "other".into())),
        "{labels:?}"
    );
    assert!(
        crops
            .iter()
            .all(|c| c["split"] == "val" && c["distance_m"].is_null())
    );
    let frames = lines(&out.join("frames.jsonl"));
    assert_eq!(
        frames[0]["sensors"][0]["crop_index"]
            .as_u64()
            .map(|i| crops[i as usize]["label"].clone()),
        Some(serde_json::json!(1))
    );
}

#[test]
fn a_bad_yolo_label_names_the_file_and_line() {
    let dir = temp_dir("dataset-bad-label");
    photo(&dir, "0 0.15 0.3 0.1 0.2\n0 0.5 abc 0.1 0.1\n");
    let run = rover(&[
        "vision",
        "dataset",
        "--from",
        dir.to_str().unwrap(),
        "--out",
        dir.join("set").to_str().unwrap(),
    ]);
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains("shot.txt:2:") && run.stderr.contains("`abc`"),
        "{}",
        run.stderr
    );
    std::fs::write(dir.join("shot.txt"), "0 0.5 0.5 0.1\n").unwrap();
    let run = rover(&[
        "vision",
        "dataset",
        "--from",
        dir.to_str().unwrap(),
        "--out",
        dir.join("set").to_str().unwrap(),
    ]);
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains("shot.txt:1: 4 fields"),
        "{}",
        run.stderr
    );
}
