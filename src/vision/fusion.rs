//! Repeated sightings of sensors → one estimate per sensor, with its
//! uncertainty. Each sighting is a point in the map frame with a standard
//! deviation; a sighting within the gate of a track joins it (the nearest
//! one), else it starts a track. A track is a sensor once it has been seen
//! `min_sightings` times with a mean score of at least `min_mean_score`,
//! so a single false blob never becomes a sensor; and in at least
//! `min_seen_fraction` of the frames that had it in view, when the caller
//! counts those ([`SightingFusion::looked`]): a sensor is found in most
//! frames that show it, a blue patch that fools the classifier from one
//! angle only in a few.

/// Rover's choices, none from the seed (it never placed detections on a map).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionParams {
    /// A sighting this close (or within 3 σ) to a track is that track.
    pub gate_m: f64,
    pub min_sightings: u32,
    pub min_mean_score: f32,
    /// Tracks whose estimates end up this close are one sensor (two real
    /// sensors closer than this are reported as one).
    pub merge_m: f64,
    /// Of the frames that had a track in view, the share it must have
    /// been seen in. Rover's choice: the plant's sensors are found in
    /// 0.6–0.9 of them, the blue paint that fooled the classifier in 0.05.
    pub min_seen_fraction: f64,
}

impl Default for FusionParams {
    fn default() -> Self {
        FusionParams {
            gate_m: 0.4,
            // 3 frames at 15 Hz: 0.2 s of looking.
            min_sightings: 3,
            min_mean_score: 0.5,
            merge_m: 0.4,
            min_seen_fraction: 0.25,
        }
    }
}

/// One detection placed in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub sigma_m: f64,
    pub score: f32,
}

/// The fused estimate of one sensor (or, until confirmed, a candidate).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Track {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    /// Standard deviation of the position estimate.
    pub sigma_m: f64,
    pub sightings: u32,
    /// Frames that had it in view (at least its sightings).
    pub looks: u32,
    pub mean_score: f32,
    #[serde(skip)]
    weight: f64,
    /// Weighted sum of squared distances from the mean (West's algorithm).
    #[serde(skip)]
    spread: f64,
    #[serde(skip)]
    score_sum: f32,
}

impl Track {
    fn new(s: &Sighting) -> Track {
        Track {
            x_m: s.x_m,
            y_m: s.y_m,
            z_m: s.z_m,
            sigma_m: s.sigma_m,
            sightings: 1,
            looks: 1,
            mean_score: s.score,
            weight: 1.0 / (s.sigma_m * s.sigma_m),
            spread: 0.0,
            score_sum: s.score,
        }
    }

    fn distance_m(&self, x: f64, y: f64) -> f64 {
        (self.x_m - x).hypot(self.y_m - y)
    }

    /// Take in `n` sightings of total weight `w` at `xyz`, their own
    /// spread and score sum.
    fn absorb(&mut self, w: f64, xyz: (f64, f64, f64), spread: f64, score: f32, n: u32) {
        let total = self.weight + w;
        let (dx, dy, dz) = (xyz.0 - self.x_m, xyz.1 - self.y_m, xyz.2 - self.z_m);
        self.x_m += dx * w / total;
        self.y_m += dy * w / total;
        self.z_m += dz * w / total;
        self.spread += spread + self.weight * w / total * (dx * dx + dy * dy);
        self.weight = total;
        self.sightings += n;
        self.looks = self.looks.max(self.sightings);
        self.score_sum += score;
        self.mean_score = self.score_sum / self.sightings as f32;
        // The weights' figure, or the scatter actually seen if larger
        // (sightings share the pose error, so they are not independent).
        let scatter = (self.spread / self.weight / f64::from(self.sightings)).sqrt();
        self.sigma_m = (1.0 / self.weight).sqrt().max(scatter);
    }
}

#[derive(Debug, Clone, Default)]
pub struct SightingFusion {
    pub params: FusionParams,
    tracks: Vec<Track>,
}

impl SightingFusion {
    pub fn new(params: FusionParams) -> SightingFusion {
        SightingFusion {
            params,
            tracks: Vec::new(),
        }
    }

    /// Add one sighting. After [`SightingFusion::looked`] for its frame,
    /// the sighting's own look was counted there; a new track counts it.
    pub fn add(&mut self, s: Sighting) {
        if !(s.x_m.is_finite() && s.y_m.is_finite() && s.sigma_m > 0.0) {
            return;
        }
        let gate = self.params.gate_m.max(3.0 * s.sigma_m);
        let nearest = self
            .tracks
            .iter_mut()
            .map(|t| (t.distance_m(s.x_m, s.y_m), t))
            .filter(|(d, _)| *d <= gate)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match nearest {
            Some((_, t)) => {
                let w = 1.0 / (s.sigma_m * s.sigma_m);
                let looks = t.looks;
                t.absorb(w, (s.x_m, s.y_m, s.z_m), 0.0, s.score, 1);
                // The frame's look was counted in `looked` (or, for a caller
                // that counts none, by the sighting itself).
                t.looks = looks.max(t.sightings);
            }
            None => self.tracks.push(Track::new(&s)),
        }
    }

    /// A frame was taken: each track `in_view(x, y, z)` says the camera
    /// saw (in range, unoccluded) counts a look, before the frame's
    /// sightings are added.
    pub fn looked(&mut self, in_view: impl Fn(f64, f64, f64) -> bool) {
        for t in &mut self.tracks {
            if in_view(t.x_m, t.y_m, t.z_m) {
                t.looks += 1;
            }
        }
    }

    /// Every track, confirmed or not.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The confirmed tracks, after merging those that ended up together.
    pub fn sensors(&mut self) -> Vec<Track> {
        self.merge();
        self.tracks
            .iter()
            .filter(|t| {
                t.sightings >= self.params.min_sightings
                    && t.mean_score >= self.params.min_mean_score
                    && f64::from(t.sightings) >= self.params.min_seen_fraction * f64::from(t.looks)
            })
            .cloned()
            .collect()
    }

    fn merge(&mut self) {
        let mut i = 0;
        while i < self.tracks.len() {
            let close = (i + 1..self.tracks.len()).find(|&j| {
                self.tracks[i].distance_m(self.tracks[j].x_m, self.tracks[j].y_m)
                    <= self.params.merge_m
            });
            match close {
                Some(j) => {
                    let other = self.tracks.swap_remove(j);
                    let looks = self.tracks[i].looks.max(other.looks);
                    self.tracks[i].absorb(
                        other.weight,
                        (other.x_m, other.y_m, other.z_m),
                        other.spread,
                        other.score_sum,
                        other.sightings,
                    );
                    // Both were in view in the same frames, mostly.
                    self.tracks[i].looks = looks.max(self.tracks[i].sightings);
                }
                None => i += 1,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn sighting(x: f64, y: f64, score: f32) -> Sighting {
        Sighting {
            x_m: x,
            y_m: y,
            z_m: 0.5,
            sigma_m: 0.05,
            score,
        }
    }

    #[test]
    fn noisy_sightings_of_two_sensors_become_two_sensors_near_the_truth() {
        let mut rng = StdRng::seed_from_u64(7);
        let mut f = SightingFusion::default();
        for _ in 0..40 {
            for (x, y) in [(1.0, 2.0), (3.0, 2.0)] {
                f.add(sighting(
                    x + rng.random_range(-0.05..0.05),
                    y + rng.random_range(-0.05..0.05),
                    0.9,
                ));
            }
        }
        let s = f.sensors();
        assert_eq!(s.len(), 2);
        for t in &s {
            let err = t.distance_m(1.0, 2.0).min(t.distance_m(3.0, 2.0));
            assert!(err < 0.03, "{t:?}");
            assert!(t.sigma_m > 0.005 && t.sigma_m < 0.05, "{t:?}");
            assert_eq!(t.sightings, 40);
        }
    }

    #[test]
    fn one_glimpse_or_low_scores_are_not_a_sensor() {
        let mut f = SightingFusion::default();
        f.add(sighting(1.0, 1.0, 0.9));
        for _ in 0..5 {
            f.add(sighting(4.0, 1.0, 0.2));
        }
        assert!(f.sensors().is_empty());
        assert_eq!(f.tracks().len(), 2);
    }

    #[test]
    fn a_track_seen_in_few_of_the_frames_that_show_it_is_not_a_sensor() {
        let mut f = SightingFusion::default();
        // Seen in 4 of 40 frames: a blue patch the classifier takes from one angle.
        for i in 0..40 {
            f.looked(|x, _, _| x < 2.0);
            if i % 10 == 0 {
                f.add(sighting(1.0, 1.0, 0.9));
            }
        }
        assert!(f.sensors().is_empty());
        assert_eq!((f.tracks()[0].sightings, f.tracks()[0].looks), (4, 40));
        // Seen in 30 of 40: a sensor.
        let mut f = SightingFusion::default();
        for i in 0..40 {
            f.looked(|_, _, _| true);
            if i % 4 != 0 {
                f.add(sighting(1.0, 1.0, 0.9));
            }
        }
        assert_eq!(f.sensors().len(), 1);
    }

    #[test]
    fn tracks_that_drift_together_merge() {
        let mut f = SightingFusion::default();
        for _ in 0..3 {
            f.add(sighting(1.0, 1.0, 0.9));
        }
        // Just outside the gate: a second track, then it moves in.
        for _ in 0..3 {
            f.add(sighting(1.45, 1.0, 0.9));
        }
        assert_eq!(f.tracks().len(), 2);
        for _ in 0..6 {
            f.add(sighting(1.2, 1.0, 0.9));
        }
        let s = f.sensors();
        assert_eq!(s.len(), 1, "{s:?}");
        assert_eq!(s[0].sightings, 12);
    }
}
