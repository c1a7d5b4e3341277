//! Planar geometry: poses, segments, rays. Frames follow the robotics convention: x forward,
//! y left, yaw counter-clockwise from +x.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A 2-D rigid transform `world_from_body`: position and heading of a body in the world.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad, counter-clockwise from +x.
    pub yaw_rad: f64,
}

impl Pose2 {
    /// A pose from its parts.
    pub fn new(x: f64, y: f64, yaw_rad: f64) -> Self {
        Pose2 { x, y, yaw_rad }
    }
    /// Position.
    pub fn position(&self) -> DVec2 {
        DVec2::new(self.x, self.y)
    }
    /// Unit vector along the body's +x axis.
    pub fn forward(&self) -> DVec2 {
        DVec2::from_angle(self.yaw_rad)
    }
    /// `self ∘ rhs`: the pose of rhs's body in this pose's parent frame.
    pub fn compose(&self, rhs: &Pose2) -> Pose2 {
        let p = self.transform_point(rhs.position());
        Pose2::new(p.x, p.y, wrap_angle(self.yaw_rad + rhs.yaw_rad))
    }
    /// A body-frame point in the parent frame.
    pub fn transform_point(&self, p: DVec2) -> DVec2 {
        self.position() + DVec2::from_angle(self.yaw_rad).rotate(p)
    }
    /// A parent-frame point in the body frame.
    pub fn inverse_transform_point(&self, p: DVec2) -> DVec2 {
        DVec2::from_angle(-self.yaw_rad).rotate(p - self.position())
    }
    /// Interpolate between two poses (yaw along the shorter arc).
    pub fn lerp(&self, other: &Pose2, t: f64) -> Pose2 {
        let dyaw = wrap_angle(other.yaw_rad - self.yaw_rad);
        Pose2::new(
            self.x + (other.x - self.x) * t,
            self.y + (other.y - self.y) * t,
            wrap_angle(self.yaw_rad + dyaw * t),
        )
    }
}

/// An angle wrapped to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

/// Where the segment p0→p1 crosses segment a→b, as the fraction along p0→p1, if it does.
pub fn segment_crossing(p0: DVec2, p1: DVec2, a: DVec2, b: DVec2) -> Option<f64> {
    let r = p1 - p0;
    let s = b - a;
    let denom = r.perp_dot(s);
    if denom.abs() < 1e-12 {
        return None;
    }
    let q = a - p0;
    let t = q.perp_dot(s) / denom;
    let u = q.perp_dot(r) / denom;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some(t)
}

/// Mirror image of `p` across the infinite line through `a` and `b`.
pub fn reflect_across_line(p: DVec2, a: DVec2, b: DVec2) -> DVec2 {
    let d = (b - a).normalize_or_zero();
    let v = p - a;
    a + d * (2.0 * v.dot(d)) - v
}

/// Distance from `p` to segment a→b.
pub fn distance_to_segment(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t).distance(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_and_inverse_agree() {
        let a = Pose2::new(3.0, -2.0, 0.7);
        let b = Pose2::new(1.0, 0.5, -1.9);
        let p = DVec2::new(0.3, 4.0);
        let ab = a.compose(&b);
        assert!((ab.transform_point(p) - a.transform_point(b.transform_point(p))).length() < 1e-12);
        assert!((a.inverse_transform_point(a.transform_point(p)) - p).length() < 1e-12);
    }

    #[test]
    fn crossing_reflection_and_wrap() {
        let t = segment_crossing(DVec2::ZERO, DVec2::new(10.0, 0.0), DVec2::new(4.0, -1.0), DVec2::new(4.0, 1.0));
        assert!((t.unwrap() - 0.4).abs() < 1e-12);
        assert!(
            segment_crossing(DVec2::ZERO, DVec2::new(3.0, 0.0), DVec2::new(4.0, -1.0), DVec2::new(4.0, 1.0)).is_none()
        );
        let r = reflect_across_line(DVec2::new(1.0, 2.0), DVec2::new(0.0, 5.0), DVec2::new(1.0, 5.0));
        assert!((r - DVec2::new(1.0, 8.0)).length() < 1e-12);
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }
}
