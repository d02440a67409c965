//! A teach session as mission text: each mark in order, with `goto`s that
//! follow the taught path where it bends, and comments saying when and
//! where each mark was taken. Not yet in `rover fmt` form: the caller
//! formats and checks it.

use super::session::{MarkKind, PathPoint, ReadTarget, Session};
use crate::places::Places;
use crate::robot::Pose2;
use std::fmt::Write as _;

/// A mark this close to a named place is that place (rover's choice: a
/// little more than the executor's arrival tolerance).
pub const PLACE_MATCH_M: f64 = 0.3;
/// The robot counts as already at a mark within this of the last `goto`.
const AT_MARK_M: f64 = 0.15;
/// The taught path is replayed through a `goto` wherever it strays more
/// than this from the straight line between the steps (Douglas–Peucker):
/// the planner then keeps to the taught route, not one of its own.
pub const BEND_TOLERANCE_M: f64 = 0.2;
/// A BLE connection fails now and then: reads get the shipped missions'
/// timeout and retries (missions/plant.mis).
const READ_POLICY: &str = "timeout 15 s on failure retry 2";

/// The mission's text. `map_rel` is the bundle as the mission names it.
pub fn mission_text(session: &Session, places: &Places, map_rel: &str) -> Result<String, String> {
    let moved = session
        .path
        .iter()
        .zip(session.path.iter().skip(1))
        .map(|(a, b)| dist(a.pose, b.pose))
        .sum::<f64>();
    if session.marks.is_empty() && moved < AT_MARK_M {
        return Err("nothing was taught: no marks, and the robot did not move".into());
    }
    let name = crate::mission::scaffold::mission_name(&session.name);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Taught with `rover teach` from {} on {}.",
        session.started_utc, session.robot
    );
    let _ = writeln!(
        out,
        "# {} mark(s), {moved:.1} m driven; the taught path is in the .teach.json beside this file.",
        session.marks.len()
    );
    let _ = writeln!(out, "mission \"{name}\" {{");
    let _ = writeln!(out, "map \"{map_rel}\"");
    let mut w = Steps {
        out,
        at: session.path.first().map(|p| p.pose),
    };
    let mut from = 0;
    for (n, mark) in session.marks.iter().enumerate() {
        let to = index_at(&session.path, mark.t_s, from);
        w.bends(&session.path[from..=to.max(from)]);
        from = to.max(from);
        let clock = mark.utc.get(11..19).unwrap_or(&mark.utc);
        let p = mark.pose;
        let where_ = format!(
            "at {:.2}, {:.2} heading {:.0} deg, {:.0} s into the teach ({clock} UTC)",
            p.x_m,
            p.y_m,
            p.theta_rad.to_degrees(),
            mark.t_s
        );
        match &mark.kind {
            MarkKind::Waypoint => match nearest_place(places, p) {
                Some(place) => {
                    w.comment(&format!("{}. waypoint {where_}: place `{place}`", n + 1));
                    w.goto_place(place, p);
                }
                None => {
                    w.comment(&format!("{}. waypoint {where_}", n + 1));
                    w.goto_xy(p, false);
                }
            },
            MarkKind::Place { name, added } => {
                if *added || places.places.contains_key(name) {
                    w.comment(&format!("{}. place `{name}` {where_}", n + 1));
                    w.goto_place(name, p);
                } else {
                    w.comment(&format!(
                        "{}. place `{name}` {where_}; not in the places file, so by its coordinates",
                        n + 1
                    ));
                    w.goto_xy(p, true);
                }
            }
            MarkKind::Read { target, why } => {
                w.comment(&format!("{}. read {where_}: {why}", n + 1));
                w.arrive(p);
                match target {
                    ReadTarget::Sensor(id) => {
                        w.line(&format!("read ble of sensor \"{id}\" {READ_POLICY}"))
                    }
                    ReadTarget::Address(a) => w.line(&format!("read ble of {a} {READ_POLICY}")),
                }
            }
            MarkKind::Wait { seconds } => {
                w.comment(&format!("{}. wait {where_}", n + 1));
                w.arrive(p);
                w.line(&format!("wait {seconds} s"));
            }
        }
    }
    if let Some(last) = session.path.last() {
        w.bends(&session.path[from..]);
        if w.at.is_none_or(|a| dist(a, last.pose) > AT_MARK_M) {
            w.comment("where the teach ended");
            w.goto_xy(last.pose, true);
        }
    }
    let mut out = w.out;
    out.push_str("}\n");
    Ok(out)
}

struct Steps {
    out: String,
    /// Where the last `goto` leaves the robot.
    at: Option<Pose2>,
}

impl Steps {
    fn line(&mut self, l: &str) {
        let _ = writeln!(self.out, "{l}");
    }

    fn comment(&mut self, c: &str) {
        let _ = writeln!(self.out, "# {c}");
    }

    fn goto_xy(&mut self, p: Pose2, heading: bool) {
        let h = if heading {
            format!(" heading {:.0} deg", p.theta_rad.to_degrees())
        } else {
            String::new()
        };
        self.line(&format!("goto {:.2} m, {:.2} m{h}", p.x_m, p.y_m));
        self.at = Some(p);
    }

    fn goto_place(&mut self, name: &str, p: Pose2) {
        self.line(&format!("goto \"{name}\""));
        self.at = Some(p);
    }

    /// A `goto` to `p` unless the robot is already there.
    fn arrive(&mut self, p: Pose2) {
        if self.at.is_none_or(|a| dist(a, p) > AT_MARK_M) {
            self.goto_xy(p, false);
        }
    }

    /// `goto`s through the bends of a stretch of the taught path (its ends
    /// are the last step and the next mark).
    fn bends(&mut self, stretch: &[PathPoint]) {
        if stretch.len() < 3 {
            return;
        }
        let pts: Vec<(f64, f64)> = stretch.iter().map(|p| (p.pose.x_m, p.pose.y_m)).collect();
        let keep = douglas_peucker(&pts, BEND_TOLERANCE_M);
        for &i in &keep[1..keep.len() - 1] {
            self.comment("on the way: the taught path bends here");
            self.goto_xy(stretch[i].pose, false);
        }
    }
}

fn dist(a: Pose2, b: Pose2) -> f64 {
    (a.x_m - b.x_m).hypot(a.y_m - b.y_m)
}

/// The first path index at or after `from` taken at `t_s` or later.
fn index_at(path: &[PathPoint], t_s: f64, from: usize) -> usize {
    (from..path.len())
        .find(|&i| path[i].t_s >= t_s - 1e-9)
        .unwrap_or(path.len().saturating_sub(1))
}

/// The named place within [`PLACE_MATCH_M`] of `p`, the nearest.
fn nearest_place(places: &Places, p: Pose2) -> Option<&str> {
    places
        .places
        .iter()
        .map(|(name, q)| (name, (q.x_m - p.x_m).hypot(q.y_m - p.y_m)))
        .filter(|&(_, d)| d <= PLACE_MATCH_M)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(name, _)| name.as_str())
}

/// The indices Douglas–Peucker keeps of `pts` at `tolerance_m`: the ends,
/// and each point that strays more than that from the line through its
/// neighbours kept.
pub fn douglas_peucker(pts: &[(f64, f64)], tolerance_m: f64) -> Vec<usize> {
    if pts.len() < 3 {
        return (0..pts.len()).collect();
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0, pts.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (far, d) = (a + 1..b)
            .map(|i| (i, segment_distance(pts[i], pts[a], pts[b])))
            .max_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap_or((a, 0.0));
        if d > tolerance_m {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    (0..pts.len()).filter(|&i| keep[i]).collect()
}

/// Distance from `p` to the segment `a`–`b`.
pub fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - (a.0 + t * dx)).hypot(p.1 - (a.1 + t * dy))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::places::Pose;

    fn pose(x_m: f64, y_m: f64, deg: f64) -> Pose2 {
        Pose2 {
            x_m,
            y_m,
            theta_rad: deg.to_radians(),
        }
    }

    fn places() -> Places {
        let mut p = Places::default();
        p.places.insert(
            "dock".into(),
            Pose {
                x_m: 0.6,
                y_m: 0.8,
                heading_deg: 180.0,
            },
        );
        p.places.insert(
            "bench".into(),
            Pose {
                x_m: 3.0,
                y_m: 0.8,
                heading_deg: 0.0,
            },
        );
        p
    }

    /// Drive east 3 m from (1, 0.8), then north 1.5 m, marking on the way.
    fn session() -> Session {
        let mut s = Session::new(
            "round",
            "maps/plant.yaml",
            "round.mis",
            "2026-12-17T11:50:00.000Z",
            "simulator",
        );
        let mut t = 0.0;
        let mut drive = |s: &mut Session, p: Pose2| {
            t += 0.5;
            s.record(PathPoint {
                t_s: t,
                pose: p,
                true_pose: None,
            });
            t
        };
        for i in 0..=20 {
            drive(&mut s, pose(1.0 + 0.1 * i as f64, 0.8, 0.0));
        }
        let t1 = drive(&mut s, pose(3.05, 0.8, 0.0));
        s.mark(
            t1,
            "2026-12-17T11:50:11.000Z",
            pose(3.05, 0.8, 0.0),
            None,
            MarkKind::Waypoint,
        );
        for i in 0..=10 {
            drive(&mut s, pose(3.05 + 0.1 * i as f64, 0.8, 0.0));
        }
        for i in 1..=15 {
            drive(&mut s, pose(4.05, 0.8 + 0.1 * i as f64, 90.0));
        }
        let t2 = drive(&mut s, pose(4.05, 2.3, 90.0));
        s.mark(
            t2,
            "2026-12-17T11:50:30.000Z",
            pose(4.05, 2.3, 90.0),
            None,
            MarkKind::Place {
                name: "corner".into(),
                added: true,
            },
        );
        s.mark(
            t2,
            "u",
            pose(4.05, 2.3, 90.0),
            None,
            MarkKind::Read {
                target: ReadTarget::Sensor("conveyor-1".into()),
                why: "nearest".into(),
            },
        );
        s.mark(
            t2,
            "u",
            pose(4.05, 2.3, 90.0),
            None,
            MarkKind::Wait { seconds: 5.0 },
        );
        s
    }

    #[test]
    fn marks_become_steps_and_the_corner_a_goto() {
        let text = mission_text(&session(), &places(), "../maps/plant.yaml").unwrap();
        let steps: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
        assert_eq!(
            steps,
            [
                "mission \"round\" {",
                "map \"../maps/plant.yaml\"",
                "goto \"bench\"",
                "goto 4.05 m, 0.80 m",
                "goto \"corner\"",
                "read ble of sensor \"conveyor-1\" timeout 15 s on failure retry 2",
                "wait 5 s",
                "}",
            ],
            "{text}"
        );
        assert!(text.contains("# 1. waypoint at 3.05, 0.80 heading 0 deg, 11 s into the teach (11:50:11 UTC): place `bench`"), "{text}");
    }

    #[test]
    fn driving_on_after_the_last_mark_ends_with_a_goto_there() {
        let mut s = session();
        let t = s.path.last().unwrap().t_s;
        s.record(PathPoint {
            t_s: t + 1.0,
            pose: pose(4.05, 3.0, 90.0),
            true_pose: None,
        });
        let text = mission_text(&s, &places(), "m.yaml").unwrap();
        assert!(
            text.contains("# where the teach ended\ngoto 4.05 m, 3.00 m heading 90 deg\n}"),
            "{text}"
        );
    }

    #[test]
    fn a_place_the_file_refused_is_kept_by_its_coordinates() {
        let mut s = session();
        for m in &mut s.marks {
            if let MarkKind::Place { added, .. } = &mut m.kind {
                *added = false;
            }
        }
        let text = mission_text(&s, &places(), "m.yaml").unwrap();
        assert!(
            text.contains(
                "not in the places file, so by its coordinates\ngoto 4.05 m, 2.30 m heading 90 deg"
            ),
            "{text}"
        );
    }

    #[test]
    fn nothing_taught_is_refused() {
        let s = Session::new("r", "m", "o", "now", "sim");
        assert!(mission_text(&s, &places(), "m.yaml").is_err());
    }

    #[test]
    fn douglas_peucker_keeps_the_corner() {
        let pts = [(0.0, 0.0), (1.0, 0.01), (2.0, 0.0), (2.0, 1.0), (2.01, 2.0)];
        assert_eq!(douglas_peucker(&pts, 0.1), vec![0, 2, 4]);
        assert_eq!(segment_distance((1.0, 1.0), (0.0, 0.0), (2.0, 0.0)), 1.0);
        assert_eq!(segment_distance((3.0, 0.0), (0.0, 0.0), (2.0, 0.0)), 1.0);
    }
}
