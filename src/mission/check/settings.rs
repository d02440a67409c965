//! The mission's settings block: each setting at most once, the robot
//! profile it names (loaded first, since the rest is checked against it),
//! the speed limit, and the map bundle with its start pose.

use super::{Checker, map_diagnostic};
use crate::bundle::Bundle;
use crate::diagnostic::did_you_mean;
use crate::map::Map;
use crate::mission::ast::{self, Item, SettingKind};
use crate::places::{Places, places_path};
use crate::profile::RobotProfile;
use crate::units::Dimension;
use std::path::{Path, PathBuf};

pub(super) struct Settings {
    pub(super) speed_limit_mps: Option<f64>,
}

impl Checker<'_> {
    pub(super) fn settings(&mut self, body: &ast::Block) -> Settings {
        let (mut map, mut robot, mut speed): (
            Option<&ast::Text>,
            Option<&ast::Name>,
            Option<&ast::Quantity>,
        ) = (None, None, None);
        for item in &body.items {
            let Item::Setting(s) = item else { continue };
            let (slot_taken, what) = match &s.kind {
                SettingKind::Map(t) => (map.replace(t).is_some(), "map"),
                SettingKind::Robot(n) => (robot.replace(n).is_some(), "robot"),
                SettingKind::SpeedLimit(q) => (speed.replace(q).is_some(), "speed limit"),
            };
            if slot_taken {
                self.error(
                    s.span,
                    format!("`{what}` is set twice"),
                    format!("keep one `{what}` setting"),
                );
            }
        }
        if let Some(name) = robot {
            self.load_robot(name);
        }
        let speed_limit_mps = speed.and_then(|q| {
            let v = self.quantity(q, Dimension::Speed, "a speed limit")?;
            let max = self.robot.max_speed_mps();
            if v <= 0.0 {
                self.error(q.span, "the speed limit must be above zero", "");
                None
            } else if v > max + 1e-9 {
                self.error(
                    q.span,
                    format!(
                        "speed limit {:.2} m/s is above what `{}` can drive ({:.2} m/s = {} km/h)",
                        v, self.robot.name, max, self.robot.max_wheel_speed_kmh
                    ),
                    format!("use at most {} km/h", self.robot.max_wheel_speed_kmh),
                );
                None
            } else {
                if v < self.robot.min_reliable_speed_kmh / 3.6 {
                    self.warn(
                        q.span,
                        format!(
                            "below {} km/h the wheel controllers of `{}` struggle",
                            self.robot.min_reliable_speed_kmh, self.robot.name
                        ),
                        "",
                    );
                }
                Some(v)
            }
        });
        if let Some(t) = map {
            self.map_span = t.span;
            self.load_bundle(t);
        }
        Settings { speed_limit_mps }
    }

    fn load_robot(&mut self, name: &ast::Name) {
        let n = &name.value;
        if n.is_empty()
            || !n
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            self.error(
                name.span,
                format!("`{n}` is not a robot profile name"),
                "name a profile in robots/, e.g. \"nexus-2wd\"",
            );
            return;
        }
        let path = self.workspace.root.join("robots").join(format!("{n}.yaml"));
        if path.is_file() {
            match RobotProfile::load(&path) {
                Ok(p) => self.robot = p,
                Err(d) => self.diags.push(d),
            }
        } else if n != "nexus-2wd" {
            let known = list_profiles(&self.workspace.root.join("robots"));
            let help = did_you_mean(n, known.iter().map(String::as_str))
                .map(|s| format!("did you mean `{s}`?"))
                .unwrap_or_else(|| {
                    format!(
                        "profiles live in {}; the built-in one is \"nexus-2wd\"",
                        self.workspace.root.join("robots").display()
                    )
                });
            self.error(name.span, format!("unknown robot profile `{n}`"), help);
        }
    }

    fn load_bundle(&mut self, text: &ast::Text) {
        let base = self.file().parent().unwrap_or(Path::new(".")).to_path_buf();
        let path = match self
            .workspace
            .resolve(self.file(), text.span, &base, &text.value)
        {
            Ok(p) => p,
            Err(d) => return self.diags.push(d),
        };
        if path.extension().is_none_or(|e| e != "yaml" && e != "yml") {
            return self.error(
                text.span,
                format!("`{}` is not a map bundle", text.value),
                "name the bundle's .yaml file, e.g. \"../maps/plant.yaml\"",
            );
        }
        if !path.is_file() {
            return self.error(
                text.span,
                format!("map bundle `{}` does not exist", text.value),
                format!("looked for {}", path.display()),
            );
        }
        // The image a map YAML names must stay in the workspace too.
        if let Ok(yaml) = std::fs::read_to_string(&path)
            && let Ok(meta) = crate::map::MapMeta::parse(&yaml)
            && !self.workspace.contains(&meta.image_path(&path))
        {
            return self.error(
                text.span,
                format!(
                    "the image of map `{}` lies outside the workspace",
                    text.value
                ),
                "keep the map's image next to its yaml",
            );
        }
        let ppath = places_path(&path);
        let key = cache_key(
            &path,
            &ppath,
            &meta_image(&path),
            self.robot.footprint_radius_m,
        );
        let cached = BUNDLE_CACHE.with(|c| {
            c.borrow()
                .as_ref()
                .filter(|(k, _)| Some(k) == key.as_ref())
                .map(|(_, b)| b.clone())
        });
        let bundle = match cached {
            Some(b) => b,
            None => match self.load_bundle_files(text, path, &ppath) {
                Some(b) => {
                    if let Some(k) = key {
                        BUNDLE_CACHE.with(|c| *c.borrow_mut() = Some((k, b.clone())));
                    }
                    b
                }
                None => return,
            },
        };
        self.bundle_start(text, &ppath, &bundle);
        self.bundle = Some(bundle);
    }

    /// Load the map and its places and ready them for the robot; `None`
    /// once the errors are pushed.
    fn load_bundle_files(
        &mut self,
        text: &ast::Text,
        path: PathBuf,
        ppath: &Path,
    ) -> Option<Bundle> {
        let map = match Map::load(&path) {
            Ok(m) => m,
            Err(e) => {
                self.diags.push(map_diagnostic(&e));
                self.error(
                    text.span,
                    format!("map bundle `{}` cannot be loaded", text.value),
                    "see the error above",
                );
                return None;
            }
        };
        let places = if ppath.is_file() {
            match Places::load(ppath) {
                Ok(p) => p,
                Err(d) => {
                    self.diags.push(d);
                    return None;
                }
            }
        } else {
            Places::default()
        };
        Some(Bundle::new(
            path,
            map,
            places,
            self.robot.footprint_radius_m,
        ))
    }

    /// Is the bundle's start pose usable?
    fn bundle_start(&mut self, text: &ast::Text, ppath: &Path, bundle: &Bundle) {
        match &bundle.start {
            Some((name, pose)) if !bundle.start_is_free() => self.error(
                text.span,
                format!(
                    "the start pose (place `{name}` at {:.2}, {:.2}) is not in free space for `{}`",
                    pose.x_m, pose.y_m, self.robot.name
                ),
                format!(
                    "move `{name}` in {} at least {} m away from walls",
                    ppath.display(),
                    self.robot.footprint_radius_m
                ),
            ),
            Some(_) => {}
            None => self.warn(
                text.span,
                "the map bundle has no `start` or `dock` place, so reachability is not checked",
                format!("add a `start` place to {}", ppath.display()),
            ),
        }
    }
}

/// The last bundle this thread loaded, for the language server, which
/// checks the same mission on every pause in typing: loading and inflating
/// the map is most of a check. Keyed by the files' paths, sizes and
/// modification times and by the footprint, so an edit on disk reloads.
type CacheKey = (Vec<(PathBuf, u64, Option<std::time::SystemTime>)>, u64);

thread_local! {
    static BUNDLE_CACHE: std::cell::RefCell<Option<(CacheKey, Bundle)>> =
        const { std::cell::RefCell::new(None) };
}

fn cache_key(
    yaml: &Path,
    places: &Path,
    image: &Option<PathBuf>,
    radius_m: f64,
) -> Option<CacheKey> {
    let mut files = Vec::new();
    for p in [Some(yaml), Some(places), image.as_deref()]
        .into_iter()
        .flatten()
    {
        let (len, mtime) = match std::fs::metadata(p) {
            Ok(m) => (m.len(), Some(m.modified().ok()?)),
            Err(_) => (0, None),
        };
        files.push((p.to_path_buf(), len, mtime));
    }
    // Without the image the map cannot load: nothing to cache.
    image.as_ref()?;
    Some((files, radius_m.to_bits()))
}

/// The image a map YAML names, if the YAML reads.
fn meta_image(yaml: &Path) -> Option<PathBuf> {
    let text = std::fs::read_to_string(yaml).ok()?;
    Some(crate::map::MapMeta::parse(&text).ok()?.image_path(yaml))
}

fn list_profiles(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            e.path()
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .collect();
    names.push("nexus-2wd".into());
    names.sort();
    names.dedup();
    names
}
