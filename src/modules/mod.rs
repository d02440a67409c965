//! The algorithm slots the executor plugs modules into, and which
//! implementations each slot has. A robot profile chooses one per slot under
//! `modules:`; what it leaves out is the seed's method.
//!
//! Each slot is a small trait, data in and data out, no I/O:
//! - [`planner::Planner`]: a route from the pose to a goal on the map plus the obstacle layer;
//! - [`follower::Follower`]: (pose, path, dt) → (v, ω) and wheel speeds;
//! - [`localizer::Localizer`]: global initialisation and tracking from scans and odometry;
//! - [`mapper::Mapper`]: SLAM per scan, finishing with a map;
//! - [`detector::Detector`]: a camera frame → detections.
//!
//! To add an implementation: write it behind the slot's trait, add a
//! variant to the slot's `Kind` enum below (its name, its one-line summary)
//! and a line to the slot's `start`/`new_*` factory. ARCHITECTURE.md walks
//! through the pure-pursuit follower as the example.

pub mod detector;
pub mod follower;
pub mod localizer;
pub mod mapper;
pub mod planner;

use serde::{Deserialize, Serialize};

/// A slot of the executor that a module fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Slot {
    Planner,
    Follower,
    Localizer,
    Mapper,
    Detector,
}

impl Slot {
    pub const ALL: [Slot; 5] = [
        Slot::Planner,
        Slot::Follower,
        Slot::Localizer,
        Slot::Mapper,
        Slot::Detector,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Slot::Planner => "planner",
            Slot::Follower => "follower",
            Slot::Localizer => "localizer",
            Slot::Mapper => "mapper",
            Slot::Detector => "detector",
        }
    }

    /// What the slot does, for `rover modules`.
    pub fn summary(self) -> &'static str {
        match self {
            Slot::Planner => "plans `goto` routes on the map and the obstacles seen",
            Slot::Follower => "turns the pose and the path into wheel speeds each control period",
            Slot::Localizer => "finds the robot on the map (`localize`) and keeps it there",
            Slot::Mapper => "builds the map during `map room` (SLAM)",
            Slot::Detector => "finds the sensors in camera frames (`detect`, `sweep`)",
        }
    }
}

/// One implementation of a slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Implementation {
    pub slot: Slot,
    pub name: &'static str,
    pub summary: &'static str,
    /// The seed's method: what a profile that does not choose gets.
    pub default: bool,
}

/// Generates a slot's `Kind` enum: names, summaries, the default first.
macro_rules! kinds {
    ($(#[$doc:meta])* $kind:ident, $slot:expr, [$($variant:ident = $name:literal : $summary:literal),+ $(,)?]) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        pub enum $kind {
            #[default]
            $($variant),+
        }

        impl $kind {
            pub const ALL: &'static [$kind] = &[$($kind::$variant),+];
            pub const SLOT: Slot = $slot;

            pub fn name(self) -> &'static str {
                match self { $($kind::$variant => $name),+ }
            }

            pub fn summary(self) -> &'static str {
                match self { $($kind::$variant => $summary),+ }
            }

            pub fn from_name(name: &str) -> Option<$kind> {
                match name { $($name => Some($kind::$variant),)+ _ => None }
            }

            pub fn implementations() -> Vec<Implementation> {
                $kind::ALL
                    .iter()
                    .map(|&k| Implementation {
                        slot: $slot,
                        name: k.name(),
                        summary: k.summary(),
                        default: k == $kind::default(),
                    })
                    .collect()
            }
        }

        impl Serialize for $kind {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> Deserialize<'de> for $kind {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<$kind, D::Error> {
                let name = String::deserialize(d)?;
                $kind::from_name(&name).ok_or_else(|| {
                    serde::de::Error::custom(format!("unknown {} `{name}`", $slot.name()))
                })
            }
        }
    };
}

kinds!(
    /// The `planner` slot's implementations.
    PlannerKind, Slot::Planner, [
    Roadmap = "roadmap": "the seed's: skeleton roadmap (max clearance), A*, cubic spline; grid A* once the lidar has seen what the map lacks",
    Grid = "grid": "grid A* on the inflated map plus the obstacles seen, line-of-sight shortcut, straight segments",
]);

kinds!(
    /// The `follower` slot's implementations.
    FollowerKind, Slot::Follower, [
    Lqr = "lqr": "the seed's: LQR on the tracking-error model, waypoint switching within 5 cm, 3 km/h wheel cap",
    PurePursuit = "pure-pursuit": "pure pursuit (Coulter 1992): steer along the arc to a point 0.25 m ahead on the path",
]);

kinds!(
    /// The `localizer` slot's implementations.
    LocalizerKind, Slot::Localizer, [
    ParticleFilter = "particle-filter": "the seed's: template matching proposes poses, the particle filter settles, beams judge rivals; tracked by scan-to-map fits",
    ScanMatch = "scan-match": "tracking only: scan-to-map fits from the pose `localize near` names; refuses `localize` without `near`",
]);

kinds!(
    /// The `mapper` slot's implementations.
    MapperKind, Slot::Mapper, [
    IcpGraph = "icp-graph": "the seed's: point-to-line ICP to a submap, keyframe pose graph with loop closures",
]);

kinds!(
    /// The `detector` slot's implementations.
    DetectorKind, Slot::Detector, [
    Mobilenet = "mobilenet": "stage one, then a MobileNetV2 on ONNX Runtime scores each candidate (models/sensor-detector.onnx): rejects the other blues",
    Hsv = "hsv": "the seed's stage one alone: HSV segmentation of the sensor blue, contours, small ones dropped; other blues pass too",
    None = "none": "no camera work: `sweep` only drives, and `detect` is refused at check time",
]);

/// Every implementation of every slot, in slot order, defaults first.
pub fn implementations() -> Vec<Implementation> {
    [
        PlannerKind::implementations(),
        FollowerKind::implementations(),
        LocalizerKind::implementations(),
        MapperKind::implementations(),
        DetectorKind::implementations(),
    ]
    .concat()
}

/// The module chosen for each slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ModuleSet {
    pub planner: PlannerKind,
    pub follower: FollowerKind,
    pub localizer: LocalizerKind,
    pub mapper: MapperKind,
    pub detector: DetectorKind,
}

impl ModuleSet {
    pub fn name(&self, slot: Slot) -> &'static str {
        match slot {
            Slot::Planner => self.planner.name(),
            Slot::Follower => self.follower.name(),
            Slot::Localizer => self.localizer.name(),
            Slot::Mapper => self.mapper.name(),
            Slot::Detector => self.detector.name(),
        }
    }
}

/// Why a name cannot fill a slot: unknown, or the name of another slot's
/// module. `help` suggests the likely one.
#[derive(Debug, Clone, PartialEq)]
pub struct BadChoice {
    pub message: String,
    pub help: String,
}

/// Resolve `name` for `slot`, or say what is wrong with it.
pub fn choose(slot: Slot, name: &str) -> Result<&'static str, BadChoice> {
    let all = implementations();
    let here: Vec<&'static str> = all
        .iter()
        .filter(|i| i.slot == slot)
        .map(|i| i.name)
        .collect();
    if let Some(n) = here.iter().find(|n| **n == name) {
        return Ok(n);
    }
    let list = here
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ");
    if let Some(other) = all.iter().find(|i| i.name == name) {
        return Err(BadChoice {
            message: format!("`{name}` is a {}, not a {}", other.slot.name(), slot.name()),
            help: format!(
                "set it under `{}:`; the {}s are {list}",
                other.slot.name(),
                slot.name()
            ),
        });
    }
    let help = match crate::diagnostic::did_you_mean(name, here.iter().copied()) {
        Some(s) => format!("did you mean `{s}`? the {}s are {list}", slot.name()),
        None => format!("the {}s are {list}", slot.name()),
    };
    Err(BadChoice {
        message: format!("unknown {} `{name}`", slot.name()),
        help,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_slot_has_one_default_and_unique_names() {
        let all = implementations();
        for slot in Slot::ALL {
            let n = all.iter().filter(|i| i.slot == slot && i.default).count();
            assert_eq!(n, 1, "{slot:?}");
        }
        let mut names: Vec<_> = all.iter().map(|i| i.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), all.len(), "a name in two slots");
    }

    #[test]
    fn choose_names_the_slot_and_suggests() {
        assert_eq!(choose(Slot::Follower, "pure-pursuit"), Ok("pure-pursuit"));
        let e = choose(Slot::Follower, "pure-persuit").unwrap_err();
        assert!(e.help.contains("did you mean `pure-pursuit`"), "{e:?}");
        let e = choose(Slot::Planner, "lqr").unwrap_err();
        assert_eq!(e.message, "`lqr` is a follower, not a planner");
    }
}
