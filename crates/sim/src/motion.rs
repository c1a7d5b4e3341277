//! How the platform moves: a route followed lap after lap with a realistic speed profile
//! (1–2 m/s, limited acceleration, slow corners, stops), controlled lateral offset and heading
//! perturbation per lap, and an optional turntable sweeping the radar back and forth.

use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::geometry::{Pose2, wrap_angle};

/// How far a lap strays from the route centreline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Perturbation {
    /// Largest lateral offset, m (offsets span 0 to this).
    pub lateral_max_m: f64,
    /// Largest heading offset from the path tangent, degrees (offsets span 0 to this).
    pub heading_max_deg: f64,
}

impl Perturbation {
    /// The map pass: on the centreline, facing along it.
    pub const NONE: Perturbation = Perturbation { lateral_max_m: 0.0, heading_max_deg: 0.0 };
    /// The paper's normal revisits: 0–1 m, 0–10°.
    pub const NORMAL: Perturbation = Perturbation { lateral_max_m: 1.0, heading_max_deg: 10.0 };
    /// The paper's hard revisits: 0–3 m, 0–40°.
    pub const HARD: Perturbation = Perturbation { lateral_max_m: 3.0, heading_max_deg: 40.0 };
}

/// A smooth random function of arc length in [−1, 1]: a sum of a few sinusoids with random
/// wavelengths (15–90 m) and phases, normalised by its amplitude bound.
#[derive(Debug, Clone)]
struct SmoothNoise {
    terms: Vec<(f64, f64, f64)>, // (weight, wavenumber, phase)
}

impl SmoothNoise {
    fn new(rng: &mut ChaCha8Rng) -> Self {
        let terms: Vec<_> = (0..3)
            .map(|_| {
                let wavelength: f64 = rng.random_range(15.0..90.0);
                (
                    rng.random_range(0.5..1.0),
                    std::f64::consts::TAU / wavelength,
                    rng.random_range(0.0..std::f64::consts::TAU),
                )
            })
            .collect();
        SmoothNoise { terms }
    }
    fn at(&self, s: f64) -> f64 {
        let total: f64 = self.terms.iter().map(|t| t.0).sum();
        self.terms.iter().map(|(w, k, p)| w * (k * s + p).sin()).sum::<f64>() / total
    }
}

/// A centreline polyline with corners rounded, parametrised by arc length.
#[derive(Debug, Clone)]
pub struct Path {
    points: Vec<DVec2>,
    cumulative: Vec<f64>,
}

impl Path {
    /// Round the corners of `waypoints` with arcs of radius up to `radius` m.
    pub fn rounded(waypoints: &[DVec2], radius: f64) -> Self {
        let mut points = Vec::new();
        if let Some(&first) = waypoints.first() {
            points.push(first);
        }
        for w in waypoints.windows(3) {
            let (a, b, c) = (w[0], w[1], w[2]);
            let (d1, d2) = ((b - a).normalize_or_zero(), (c - b).normalize_or_zero());
            let turn = d1.perp_dot(d2).atan2(d1.dot(d2));
            // Straight on, or turning back (a U-turn is made on the spot, not as a huge arc).
            if turn.abs() < 1e-3 || turn.abs() > 2.6 || radius <= 0.0 {
                points.push(b);
                continue;
            }
            let cut = (radius * (turn.abs() / 2.0).tan()).min(a.distance(b) / 2.0).min(b.distance(c) / 2.0);
            let r = cut / (turn.abs() / 2.0).tan();
            let (p0, p1) = (b - d1 * cut, b + d2 * cut);
            let normal = DVec2::new(-d1.y, d1.x) * turn.signum();
            let centre = p0 + normal * r;
            let steps = ((turn.abs() * r / 0.25).ceil() as usize).max(2);
            let start = (p0 - centre).to_angle();
            for k in 0..=steps {
                let ang = start + turn * k as f64 / steps as f64;
                points.push(centre + DVec2::from_angle(ang) * r);
            }
            let _ = p1;
        }
        if waypoints.len() > 1
            && let Some(&last) = waypoints.last()
        {
            points.push(last);
        }
        points.dedup_by(|a, b| a.distance(*b) < 1e-6);
        let mut cumulative = vec![0.0];
        for w in points.windows(2) {
            let last = *cumulative.last().unwrap_or(&0.0);
            cumulative.push(last + w[0].distance(w[1]));
        }
        Path { points, cumulative }
    }

    /// Total length, m.
    pub fn length(&self) -> f64 {
        *self.cumulative.last().unwrap_or(&0.0)
    }

    /// Position and unit tangent at arc length `s` (clamped to the path).
    pub fn at(&self, s: f64) -> (DVec2, DVec2) {
        if self.points.len() < 2 {
            return (self.points.first().copied().unwrap_or_default(), DVec2::X);
        }
        let s = s.clamp(0.0, self.length());
        let i = match self.cumulative.binary_search_by(|c| c.total_cmp(&s)) {
            Ok(i) => i.min(self.points.len() - 2),
            Err(i) => i.saturating_sub(1).min(self.points.len() - 2),
        };
        let seg = self.cumulative[i + 1] - self.cumulative[i];
        let t = if seg > 0.0 { (s - self.cumulative[i]) / seg } else { 0.0 };
        let (a, b) = (self.points[i], self.points[i + 1]);
        (a.lerp(b, t), (b - a).normalize_or(DVec2::X))
    }

    /// Curvature proxy at `s`: the heading change over the next and previous 2 m, rad.
    fn turn_near(&self, s: f64) -> f64 {
        let (_, t0) = self.at(s - 2.0);
        let (_, t1) = self.at(s + 2.0);
        t0.perp_dot(t1).atan2(t0.dot(t1)).abs()
    }

    /// The points of the path (for pictures).
    pub fn points(&self) -> &[DVec2] {
        &self.points
    }

    /// Waypoints every ~2 m covering arc length `from`..`to` (clamped), for building routes
    /// that share part of this one.
    pub fn waypoints_between(&self, from: f64, to: f64) -> Vec<DVec2> {
        let (from, to) = (from.clamp(0.0, self.length()), to.clamp(0.0, self.length()));
        let n = ((to - from) / 2.0).ceil().max(1.0) as usize;
        (0..=n).map(|k| self.at(from + (to - from) * k as f64 / n as f64).0).collect()
    }
}

/// Vehicle state sampled on a fine time grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotionSample {
    /// Time, s.
    pub t_s: f64,
    /// Vehicle pose.
    pub pose: Pose2,
    /// Arc length along the route, m.
    pub s_m: f64,
    /// Lap index.
    pub lap: usize,
    /// Lateral offset from the centreline, m (signed, + = left).
    pub lateral_m: f64,
    /// Heading offset from the path tangent, rad.
    pub heading_offset_rad: f64,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
}

/// A whole drive: laps of one path, each with its own perturbation.
#[derive(Debug, Clone)]
pub struct Trajectory {
    samples: Vec<MotionSample>,
    dt_s: f64,
}

/// Speed limits and habits of the platform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DrivingStyle {
    /// Cruise speeds are drawn from this range, m/s.
    pub speed_range_m_per_s: (f64, f64),
    /// Largest acceleration, m/s².
    pub accel_m_per_s2: f64,
    /// Largest deceleration, m/s².
    pub decel_m_per_s2: f64,
    /// Speed through sharp corners, m/s.
    pub corner_speed_m_per_s: f64,
    /// Expected stops per 100 m.
    pub stops_per_100m: f64,
}

impl Default for DrivingStyle {
    fn default() -> Self {
        DrivingStyle {
            speed_range_m_per_s: (1.0, 2.0),
            accel_m_per_s2: 0.5,
            decel_m_per_s2: 0.8,
            corner_speed_m_per_s: 0.8,
            stops_per_100m: 0.3,
        }
    }
}

impl Trajectory {
    /// Drive `path` once per entry of `laps` (each lap's perturbation), from a standstill.
    pub fn drive(path: &Path, laps: &[Perturbation], style: &DrivingStyle, seed: u64) -> Self {
        let dt = 0.01;
        // A platform that cannot move would never finish.
        let style = &DrivingStyle {
            speed_range_m_per_s: (
                style.speed_range_m_per_s.0.max(0.1),
                style.speed_range_m_per_s.1.max(style.speed_range_m_per_s.0.max(0.1)),
            ),
            accel_m_per_s2: style.accel_m_per_s2.max(0.05),
            decel_m_per_s2: style.decel_m_per_s2.max(0.05),
            corner_speed_m_per_s: style.corner_speed_m_per_s.max(0.1),
            ..*style
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut samples = Vec::new();
        let (mut t, mut v) = (0.0, 0.0);
        let length = path.length();
        for (lap, p) in laps.iter().enumerate() {
            let lateral = SmoothNoise::new(&mut rng);
            let heading = SmoothNoise::new(&mut rng);
            let mut s = 0.0;
            let mut cruise = rng.random_range(style.speed_range_m_per_s.0..=style.speed_range_m_per_s.1);
            let mut next_change = rng.random_range(8.0..20.0);
            // A stop: brake when the stop point is reached, stand still for the dwell, go on.
            let mut stop: Option<(f64, Option<f64>)> = None; // (dwell, time the car came to rest)
            let mut next_stop_s = next_stop(&mut rng, style);
            // Offsets fade in over the first 10 m of a lap so laps join without jumps.
            let fade = |s: f64| (s / 10.0).min(1.0);
            while s < length {
                if t >= next_change {
                    cruise = rng.random_range(style.speed_range_m_per_s.0..=style.speed_range_m_per_s.1);
                    next_change = t + rng.random_range(8.0..20.0);
                }
                if stop.is_none() && s >= next_stop_s {
                    stop = Some((rng.random_range(2.0..5.0), None));
                }
                let mut target = cruise;
                if path.turn_near(s + v * 2.0) > 0.5 {
                    target = target.min(style.corner_speed_m_per_s);
                }
                if let Some((dwell, rest)) = stop {
                    match rest {
                        None if v < 1e-6 => stop = Some((dwell, Some(t))),
                        Some(t_rest) if t - t_rest >= dwell => {
                            stop = None;
                            next_stop_s = s + next_stop(&mut rng, style);
                        }
                        _ => {}
                    }
                    if stop.is_some() {
                        target = 0.0;
                    }
                }
                let dv = (target - v).clamp(-style.decel_m_per_s2 * dt, style.accel_m_per_s2 * dt);
                v = (v + dv).max(0.0);
                let (c, tangent) = path.at(s);
                let d = p.lateral_max_m * lateral.at(s) * fade(s);
                let h = p.heading_max_deg.to_radians() * heading.at(s) * fade(s);
                let normal = DVec2::new(-tangent.y, tangent.x);
                let pos = c + normal * d;
                let pose = Pose2::new(pos.x, pos.y, wrap_angle(tangent.to_angle() + h));
                samples.push(MotionSample {
                    t_s: t,
                    pose,
                    s_m: s,
                    lap,
                    lateral_m: d,
                    heading_offset_rad: h,
                    speed_m_per_s: v,
                });
                s += v * dt;
                t += dt;
            }
        }
        Trajectory { samples, dt_s: dt }
    }

    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.t_s)
    }

    /// The state at time `t` (interpolated; clamped to the drive).
    pub fn at(&self, t: f64) -> MotionSample {
        let n = self.samples.len();
        if n == 0 {
            return MotionSample {
                t_s: t,
                pose: Pose2::default(),
                s_m: 0.0,
                lap: 0,
                lateral_m: 0.0,
                heading_offset_rad: 0.0,
                speed_m_per_s: 0.0,
            };
        }
        let x = (t / self.dt_s).clamp(0.0, (n - 1) as f64);
        let i = (x.floor() as usize).min(n.saturating_sub(2));
        let f = x - i as f64;
        let (a, b) = (&self.samples[i], &self.samples[(i + 1).min(n - 1)]);
        if a.lap != b.lap {
            // Passes of an open route start over at its beginning: no pose between them.
            let nearest = if f < 0.5 { a } else { b };
            return MotionSample { t_s: t, ..*nearest };
        }
        MotionSample { t_s: t, pose: a.pose.lerp(&b.pose, f), ..*a }
    }
}

fn next_stop(rng: &mut ChaCha8Rng, style: &DrivingStyle) -> f64 {
    if style.stops_per_100m <= 0.0 {
        return f64::INFINITY;
    }
    // Exponential spacing with the given rate.
    let u: f64 = rng.random_range(1e-9..1.0);
    -u.ln() * 100.0 / style.stops_per_100m
}

/// A turntable sweeping ±`half_range` with a trapezoidal speed profile and dwell at the ends;
/// speed and dwell vary from sweep to sweep, as a cheap platform's do.
#[derive(Debug, Clone)]
pub struct Turntable {
    /// (start time, start angle, end angle, duration, accel time, dwell after) per sweep.
    sweeps: Vec<Sweep>,
}

#[derive(Debug, Clone, Copy)]
struct Sweep {
    t0: f64,
    from: f64,
    to: f64,
    accel_time: f64,
    cruise_time: f64,
    peak_rate: f64,
}

impl Sweep {
    fn moving_time(&self) -> f64 {
        2.0 * self.accel_time + self.cruise_time
    }
    fn angle(&self, t: f64) -> f64 {
        let dir = (self.to - self.from).signum();
        let (ta, tc, w) = (self.accel_time, self.cruise_time, self.peak_rate);
        let travelled = if t <= 0.0 {
            0.0
        } else if t < ta {
            0.5 * w / ta * t * t
        } else if t < ta + tc {
            0.5 * w * ta + w * (t - ta)
        } else if t < 2.0 * ta + tc {
            let u = t - ta - tc;
            0.5 * w * ta + w * tc + w * u - 0.5 * w / ta * u * u
        } else {
            (self.to - self.from).abs()
        };
        self.from + dir * travelled
    }
}

/// Turntable settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TurntableSpec {
    /// Sweep half range, degrees (the sweep covers ±this).
    pub half_range_deg: f64,
    /// Peak angular speed, degrees/s.
    pub max_rate_deg_per_s: f64,
    /// Angular acceleration, degrees/s².
    pub accel_deg_per_s2: f64,
    /// Dwell at each end, s.
    pub dwell_s: f64,
    /// Radar position on the turntable (ahead of the axis), m.
    pub arm_m: f64,
}

impl Default for TurntableSpec {
    fn default() -> Self {
        // The paper's platform: 180° at up to 150°/s, starting and stopping at the ends.
        TurntableSpec {
            half_range_deg: 90.0,
            max_rate_deg_per_s: 150.0,
            accel_deg_per_s2: 600.0,
            dwell_s: 0.3,
            arm_m: 0.04,
        }
    }
}

impl Turntable {
    /// Sweeps covering `duration_s`.
    pub fn new(spec: &TurntableSpec, duration_s: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sweeps = Vec::new();
        if !(spec.half_range_deg > 0.0 && spec.max_rate_deg_per_s > 0.0 && spec.accel_deg_per_s2 > 0.0) {
            return Turntable { sweeps };
        }
        let (mut t, mut from) = (0.0, -spec.half_range_deg.to_radians());
        while t <= duration_s + 5.0 {
            let to = -from;
            let rate = spec.max_rate_deg_per_s.to_radians() * rng.random_range(0.85..1.0);
            let accel = spec.accel_deg_per_s2.to_radians() * rng.random_range(0.8..1.2);
            let dist = (to - from).abs();
            let mut accel_time = rate / accel;
            let mut peak = rate;
            if accel * accel_time * accel_time > dist {
                accel_time = (dist / accel).sqrt();
                peak = accel * accel_time;
            }
            let cruise_time = (dist - peak * accel_time) / peak;
            let dwell = spec.dwell_s * rng.random_range(0.6..1.5);
            let sweep = Sweep { t0: t, from, to, accel_time, cruise_time, peak_rate: peak };
            t += sweep.moving_time() + dwell;
            sweeps.push(sweep);
            from = to;
        }
        Turntable { sweeps }
    }

    /// Angle at time `t`, rad (0 = facing the vehicle's +x).
    pub fn angle_rad(&self, t: f64) -> f64 {
        let i = match self.sweeps.binary_search_by(|s| s.t0.total_cmp(&t)) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        self.sweeps.get(i).map_or(0.0, |s| s.angle(t - s.t0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Path {
        Path::rounded(
            &[
                DVec2::new(0.0, 0.0),
                DVec2::new(60.0, 0.0),
                DVec2::new(60.0, 60.0),
                DVec2::new(0.0, 60.0),
                DVec2::new(0.0, 0.0),
            ],
            4.0,
        )
    }

    #[test]
    fn drive_respects_speed_offsets_and_acceleration() {
        let path = square();
        let traj = Trajectory::drive(&path, &[Perturbation::NONE, Perturbation::HARD], &DrivingStyle::default(), 3);
        let mut max_lat: f64 = 0.0;
        let mut max_head: f64 = 0.0;
        let mut prev_v = 0.0;
        for s in &traj.samples {
            assert!(s.speed_m_per_s <= 2.0 + 1e-9);
            assert!((s.speed_m_per_s - prev_v).abs() <= 0.8 * 0.01 + 1e-9, "acceleration limit");
            prev_v = s.speed_m_per_s;
            if s.lap == 0 {
                assert_eq!(s.lateral_m, 0.0);
            } else {
                max_lat = max_lat.max(s.lateral_m.abs());
                max_head = max_head.max(s.heading_offset_rad.abs());
            }
        }
        assert!(max_lat <= 3.0 && max_lat > 1.5, "lateral offsets span most of 0–3 m: {max_lat}");
        assert!(max_head <= 40f64.to_radians() && max_head > 20f64.to_radians());
        // Two laps of 240 m at 1–2 m/s take 2–8 minutes.
        assert!((240.0..480.0).contains(&traj.duration_s()), "{}", traj.duration_s());
    }

    #[test]
    fn stops_bring_the_platform_to_rest_for_seconds() {
        let style = DrivingStyle { stops_per_100m: 3.0, ..DrivingStyle::default() };
        let traj = Trajectory::drive(&square(), &[Perturbation::NONE], &style, 8);
        // Longest run of standstill samples (10 ms each) away from the very start.
        let (mut run, mut longest) = (0usize, 0usize);
        for s in traj.samples.iter().skip(200) {
            run = if s.speed_m_per_s < 1e-6 { run + 1 } else { 0 };
            longest = longest.max(run);
        }
        assert!(longest >= 200, "longest stop {} s", longest as f64 * 0.01);
    }

    #[test]
    fn turntable_sweeps_within_range_and_not_at_constant_speed() {
        let tt = Turntable::new(&TurntableSpec::default(), 30.0, 1);
        let mut rates = Vec::new();
        let mut prev = tt.angle_rad(0.0);
        for k in 1..3000 {
            let a = tt.angle_rad(k as f64 * 0.01);
            assert!(a.abs() <= std::f64::consts::FRAC_PI_2 + 1e-9);
            let rate = (a - prev).abs() / 0.01;
            assert!(rate <= 150f64.to_radians() * 1.001);
            rates.push(rate);
            prev = a;
        }
        let still = rates.iter().filter(|&&r| r < 1e-6).count();
        let fast = rates.iter().filter(|&&r| r > 100f64.to_radians()).count();
        assert!(still > 100 && fast > 1000, "dwell {still}, fast {fast}");
    }
}
