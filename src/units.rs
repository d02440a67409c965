//! Units of the mission language. Every quantity a technician writes carries a
//! unit; the checked plan holds SI values only (m, s, rad, m/s, fraction).

use std::f64::consts::PI;
use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    Length,
    Time,
    Angle,
    Speed,
    Ratio,
}

impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Dimension::Length => "a length",
            Dimension::Time => "a duration",
            Dimension::Angle => "an angle",
            Dimension::Speed => "a speed",
            Dimension::Ratio => "a percentage",
        })
    }
}

impl Dimension {
    /// Units a user may write for this dimension, for help lines.
    pub fn examples(self) -> &'static str {
        match self {
            Dimension::Length => "m, cm or mm, e.g. `0.8 m`",
            Dimension::Time => "s, min or h, e.g. `15 s`",
            Dimension::Angle => "deg or rad, e.g. `90 deg`",
            Dimension::Speed => "m/s or km/h, e.g. `2 km/h`",
            Dimension::Ratio => "%, e.g. `50 %`",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// The canonical spelling `rover fmt` writes.
    pub symbol: &'static str,
    pub dimension: Dimension,
    /// Multiply by this to get SI.
    pub to_si: f64,
}

const UNITS: &[(&[&str], Unit)] = &[
    (
        &["m", "meter", "meters", "metre", "metres"],
        unit("m", Dimension::Length, 1.0),
    ),
    (
        &[
            "cm",
            "centimeter",
            "centimeters",
            "centimetre",
            "centimetres",
        ],
        unit("cm", Dimension::Length, 0.01),
    ),
    (
        &[
            "mm",
            "millimeter",
            "millimeters",
            "millimetre",
            "millimetres",
        ],
        unit("mm", Dimension::Length, 0.001),
    ),
    (
        &["s", "sec", "secs", "second", "seconds"],
        unit("s", Dimension::Time, 1.0),
    ),
    (
        &["min", "mins", "minute", "minutes"],
        unit("min", Dimension::Time, 60.0),
    ),
    (&["h", "hour", "hours"], unit("h", Dimension::Time, 3600.0)),
    (
        &["deg", "degree", "degrees", "°"],
        unit("deg", Dimension::Angle, PI / 180.0),
    ),
    (
        &["rad", "radian", "radians"],
        unit("rad", Dimension::Angle, 1.0),
    ),
    (&["m/s"], unit("m/s", Dimension::Speed, 1.0)),
    (
        &["km/h", "kmh"],
        unit("km/h", Dimension::Speed, 1000.0 / 3600.0),
    ),
    (&["%", "percent"], unit("%", Dimension::Ratio, 0.01)),
];

const fn unit(symbol: &'static str, dimension: Dimension, to_si: f64) -> Unit {
    Unit {
        symbol,
        dimension,
        to_si,
    }
}

impl Unit {
    /// Look up a spelling, case-insensitively. The grammar only admits known
    /// spellings, so `None` means the grammar and this table disagree.
    pub fn parse(text: &str) -> Option<Unit> {
        let lower = text.to_lowercase();
        UNITS
            .iter()
            .find(|(names, _)| names.contains(&lower.as_str()))
            .map(|(_, u)| *u)
    }
}

/// Every unit, by its canonical spelling (for completion).
pub fn all_units() -> impl Iterator<Item = Unit> {
    UNITS.iter().map(|(_, u)| *u)
}

/// Format an SI value for people: lengths in m, durations in s/min/h.
pub fn human_duration(seconds: f64) -> String {
    if seconds < 90.0 {
        format!("{seconds:.0} s")
    } else if seconds < 5400.0 {
        format!("{:.1} min", seconds / 60.0)
    } else {
        format!("{:.1} h", seconds / 3600.0)
    }
}
