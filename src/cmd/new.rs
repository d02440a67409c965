//! `rover new`: starting files. `new mission` writes a commented mission on
//! a map bundle; `new map` turns a floor-plan image into a map bundle.
//! Neither overwrites a file that exists.

use crate::exit::{Outcome, eprint_diags};
use crate::map::{Map, OccupancyGrid};
use crate::mission::{check::map_diagnostic, fmt, scaffold};
use crate::places::{Places, places_path};
use crate::source::Source;
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};

/// A floor-plan pixel darker than this (luma 0..=255, i.e. below half
/// brightness) is a wall; lighter is free floor. Plans are drawn black on
/// white, so the midpoint separates them whatever the anti-aliasing.
pub const PLAN_DARK_BELOW_LUMA: u8 = 128;

/// `NAME` → `NAME.ext`, unless it already ends so.
fn with_ext(name: &Path, ext: &str) -> PathBuf {
    if name.extension().is_some_and(|e| e == ext) {
        name.to_path_buf()
    } else {
        let mut s = name.as_os_str().to_owned();
        s.push(format!(".{ext}"));
        PathBuf::from(s)
    }
}

/// Write `bytes` to a new file; an existing one is an error, never replaced.
fn create_new(path: &Path, bytes: &[u8]) -> Result<(), Outcome> {
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path);
    let result = file.and_then(|mut f| f.write_all(bytes));
    result.map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            return refuse_existing(path);
        }
        eprintln!("error: cannot write {}: {e}", path.display());
        Outcome::IoError
    })
}

fn refuse_existing(path: &Path) -> Outcome {
    eprintln!(
        "error: {} exists; rover new does not overwrite files\n   = help: choose another name or remove the file",
        path.display()
    );
    Outcome::IoError
}

pub fn mission(name: &Path, map: &Path) -> Outcome {
    let path = with_ext(name, "mis");
    if path.exists() {
        return refuse_existing(&path);
    }
    if let Err(e) = Map::load(map) {
        eprint_diags(&[map_diagnostic(&e)], None);
        return Outcome::Invalid;
    }
    let places_file = places_path(map);
    let places = match Places::load(&places_file) {
        Ok(p) => p,
        Err(d) => {
            eprint_diags(&[d], None);
            return Outcome::Invalid;
        }
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let map_rel = relative(&abs(map), &abs(dir));
    let title = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "new mission".into());
    let places_rel = relative(&abs(&places_file), &abs(dir));
    let text = scaffold::starting_mission(&title, &map_rel, &places_rel, &places);
    // Written in `rover fmt` form, so that formatting it changes nothing.
    let text = match fmt::format_source(&Source::new(&path, text.clone())) {
        Ok(t) => t,
        Err(d) => {
            eprint_diags(&d, Some(&Source::new(&path, text)));
            return Outcome::Invalid;
        }
    };
    match create_new(&path, text.as_bytes()) {
        Ok(()) => {
            println!(
                "wrote {}; check it with `rover check {}`",
                path.display(),
                path.display()
            );
            Outcome::Ok
        }
        Err(o) => o,
    }
}

pub fn map(name: &Path, from: &Path, resolution_m: f64) -> Outcome {
    if !(resolution_m.is_finite() && (0.001..=1.0).contains(&resolution_m)) {
        eprintln!(
            "error: resolution {resolution_m} m is out of range\n   = help: use 1mm to 1m per pixel, e.g. --resolution 0.05m"
        );
        return Outcome::IoError;
    }
    let yaml = with_ext(name, "yaml");
    let stem = yaml
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let pgm_name = format!("{stem}.pgm");
    let places_file = places_path(&yaml);
    for p in [&yaml, &yaml.with_file_name(&pgm_name), &places_file] {
        if p.exists() {
            return refuse_existing(p);
        }
    }
    let bytes = match std::fs::read(from) {
        Ok(b) => b,
        Err(e) => {
            eprintln!(
                "error: cannot read {}: {}",
                from.display(),
                crate::yaml::io_reason(&e)
            );
            return Outcome::IoError;
        }
    };
    let grid = match grid_from_plan(&bytes, resolution_m) {
        Ok(g) => g,
        Err(msg) => {
            eprintln!(
                "error: {}: {msg}\n   = help: give a PNG (or JPEG) floor plan, walls dark on a light floor",
                from.display()
            );
            return Outcome::Invalid;
        }
    };
    let map = Map::from_grid(grid, &pgm_name);
    if let Err(e) = map.save(&yaml) {
        eprint_diags(&[map_diagnostic(&e)], None);
        return Outcome::IoError;
    }
    let places = "# Named places, known sensors and zones of this map (map frame, metres),\n\
                  # as in maps/plant.places.yaml, e.g.\n\
                  #   dock: { x_m: 0.6, y_m: 0.8, heading_deg: 180 }\n\
                  places: {}\nsensors: []\nzones: {}\n";
    if let Err(o) = create_new(&places_file, places.as_bytes()) {
        return o;
    }
    println!(
        "wrote {} ({} x {} cells at {resolution_m} m), {} and {}",
        yaml.display(),
        map.grid.width,
        map.grid.height,
        yaml.with_file_name(&pgm_name).display(),
        places_file.display()
    );
    Outcome::Ok
}

/// The occupancy grid of a floor-plan image: pixels darker than
/// [`PLAN_DARK_BELOW_LUMA`] are occupied, the rest free; the image's top row
/// is the map's north edge, origin at its south-west corner.
pub fn grid_from_plan(bytes: &[u8], resolution_m: f64) -> Result<OccupancyGrid, String> {
    let image =
        image::load_from_memory(bytes).map_err(|e| format!("not a readable image ({e})"))?;
    let (w, h) = (image.width(), image.height());
    if w == 0
        || h == 0
        || w as usize > crate::map::MAX_SIDE_PX
        || h as usize > crate::map::MAX_SIDE_PX
    {
        return Err(format!(
            "the image is {w} x {h} pixels; the map needs 1 to {} a side",
            crate::map::MAX_SIDE_PX
        ));
    }
    let luma = image.to_luma8();
    let mut grid = OccupancyGrid::filled(w as usize, h as usize, resolution_m, 0);
    for (x, y, p) in luma.enumerate_pixels() {
        let occupied = p.0[0] < PLAN_DARK_BELOW_LUMA;
        // Image rows go down from the top; grid rows go up from the bottom.
        grid.set(
            x as usize,
            (h - 1 - y) as usize,
            if occupied { 100 } else { 0 },
        );
    }
    Ok(grid)
}

fn abs(p: &Path) -> PathBuf {
    let p = if p.as_os_str().is_empty() {
        Path::new(".")
    } else {
        p
    };
    p.canonicalize()
        .unwrap_or_else(|_| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()))
}

/// `target` written relative to the folder `base`, with `/` separators.
fn relative(target: &Path, base: &Path) -> String {
    let t: Vec<Component> = target.components().collect();
    let b: Vec<Component> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = vec!["..".into(); b.len() - common];
    parts.extend(
        t[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    parts.join("/")
}
