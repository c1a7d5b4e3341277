//! A recorded sequence: one world, one route driven in passes (the first is the map pass),
//! parked cars that change between passes, people and cars that move, an optional turntable,
//! and the radar. Frames are simulated independently from their index, so any subset can be
//! computed in parallel and the result does not depend on the order.

use glam::DVec2;
use mmplace_core::{RadarConfig, RawFrame};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::areas;
use crate::geometry::{Pose2, wrap_angle};
use crate::motion::{DrivingStyle, Path, Perturbation, Trajectory, Turntable, TurntableSpec};
use crate::radar::{Echo, FrontEndSpec, RadarSim, SceneView};
use crate::world::{Area, Builder, Kind, ObjectSet, Scatterer, World, cell_seed};

/// When the turntable runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TurntableUse {
    /// The radar is fixed, facing forward.
    Off,
    /// Sweeping for the whole sequence.
    On,
    /// Sweeping for the first N frames, then parked facing forward.
    FirstFrames(usize),
    /// Sweeping for the first half of each pass's route, then parked facing forward (so map
    /// and revisits match place by place).
    FirstHalfOfEachPass,
}

/// Everything that defines a sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SequenceSpec {
    /// Area type.
    pub area: Area,
    /// World seed (sequences with the same area and world seed share the world).
    pub world_seed: u64,
    /// Route waypoints, m (corners are rounded when driven); every pass drives all of it.
    pub route: Vec<DVec2>,
    /// One entry per pass: the first is the map pass.
    pub passes: Vec<Perturbation>,
    /// Turntable use.
    pub turntable: TurntableUse,
    /// Seed for motion, dynamics, parked cars and noise.
    pub seed: u64,
}

/// Ground truth of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Frame index.
    pub index: usize,
    /// Time of the first chirp, s.
    pub t_s: f64,
    /// Vehicle pose.
    pub vehicle: Pose2,
    /// Radar pose (vehicle ∘ turntable ∘ mounting offset).
    pub radar: Pose2,
    /// Turntable angle, rad (0 when off).
    pub turntable_rad: f64,
    /// Whether the turntable was sweeping.
    pub turntable_on: bool,
    /// Pass index (0 = map pass).
    pub pass: usize,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Arc length along the route, m.
    pub route_s_m: f64,
}

/// A person or car moving back and forth along a segment.
#[derive(Debug, Clone, Copy)]
struct Mover {
    a: DVec2,
    b: DVec2,
    speed: f64,
    t_offset: f64,
    car: bool,
    phase: f32,
}

impl Mover {
    fn state(&self, t: f64) -> (DVec2, DVec2) {
        let len = self.a.distance(self.b).max(1e-3);
        let period = 2.0 * len / self.speed;
        let u = ((t + self.t_offset) % period + period) % period;
        let dir = (self.b - self.a) / len;
        if u * self.speed < len {
            (self.a + dir * (u * self.speed), dir * self.speed)
        } else {
            (self.b - dir * (u * self.speed - len), -dir * self.speed)
        }
    }

    fn scatterers(&self, t: f64, out: &mut Vec<(Scatterer, DVec2)>) {
        let (p, v) = self.state(t);
        let f = v.normalize_or(DVec2::X);
        let l = DVec2::new(-f.y, f.x);
        let mut push = |pos: DVec2, rcs: f32, k: u32| {
            let s = Scatterer {
                position: pos,
                rcs_m2: rcs,
                phase_rad: self.phase + k as f32 * 1.7,
                normal: None,
                specular: 0.0,
                height_m: if self.car { 1.5 } else { 1.8 },
                kind: if self.car { Kind::MovingCar } else { Kind::Pedestrian },
            };
            out.push((s, v));
        };
        if self.car {
            for (k, c) in
                [f * 2.2 + l * 0.9, f * 2.2 - l * 0.9, -f * 2.2 + l * 0.9, -f * 2.2 - l * 0.9].into_iter().enumerate()
            {
                push(p + c, 4.0, k as u32);
            }
            push(p + l * 0.9, 1.0, 5);
            push(p - l * 0.9, 1.0, 6);
        } else {
            push(p, 0.5, 0);
            push(p + l * 0.2, 0.08, 1);
            push(p - l * 0.2, 0.08, 2);
        }
    }
}

/// A sequence ready to simulate.
#[derive(Debug)]
pub struct Sequence {
    spec: SequenceSpec,
    world: World,
    /// Parked cars, one set per pass.
    parked: Vec<ObjectSet>,
    movers: Vec<Mover>,
    path: Path,
    trajectory: Trajectory,
    turntable: Option<Turntable>,
    turntable_spec: TurntableSpec,
    radar: RadarSim,
    frames: usize,
}

/// Mounting of the radar on the vehicle (or on the turntable's arm), m ahead of the axis.
const MOUNT_OFFSET_M: f64 = 0.25;

impl Sequence {
    /// Build the world, the drive and the radar of `spec`.
    pub fn new(
        spec: &SequenceSpec,
        config: &RadarConfig,
        front_end: FrontEndSpec,
        device_seed: u64,
    ) -> Result<Self, SimError> {
        if spec.passes.is_empty() || spec.route.len() < 2 {
            return Err(SimError::Spec("a sequence needs at least one pass and a route of two waypoints".into()));
        }
        let world = areas::generate(spec.area, spec.world_seed, std::slice::from_ref(&spec.route));
        let path = Path::rounded(&spec.route, 4.0);
        let trajectory =
            Trajectory::drive(&path, &spec.passes, &DrivingStyle::default(), cell_seed(spec.seed, 1, 0, 0x7A));
        let frames = (trajectory.duration_s() / config.frame_period_s).floor() as usize;
        if frames == 0 {
            return Err(SimError::Spec("the drive is shorter than one frame".into()));
        }
        let turntable_spec = TurntableSpec::default();
        let turntable = (spec.turntable != TurntableUse::Off)
            .then(|| Turntable::new(&turntable_spec, trajectory.duration_s(), cell_seed(spec.seed, 2, 0, 0x77)));
        let parked = parked_cars(&world, spec.passes.len(), spec.seed);
        let movers = movers(&world, &path, spec.seed);
        let radar = RadarSim::new(config, front_end, device_seed)?;
        Ok(Sequence {
            spec: spec.clone(),
            world,
            parked,
            movers,
            path,
            trajectory,
            turntable,
            turntable_spec,
            radar,
            frames,
        })
    }

    /// Frames in the sequence.
    pub fn frame_count(&self) -> usize {
        self.frames
    }
    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The driven path (centreline).
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// The radar.
    pub fn radar(&self) -> &RadarSim {
        &self.radar
    }
    /// The spec it was built from.
    pub fn spec(&self) -> &SequenceSpec {
        &self.spec
    }

    fn turntable_on(&self, frame: usize) -> bool {
        match self.spec.turntable {
            TurntableUse::Off => false,
            TurntableUse::On => true,
            TurntableUse::FirstFrames(n) => frame < n,
            TurntableUse::FirstHalfOfEachPass => {
                let t = frame as f64 * self.radar.config().frame_period_s;
                self.trajectory.at(t).s_m < self.path.length() / 2.0
            }
        }
    }

    fn frame_of_time(&self, t: f64) -> usize {
        (t / self.radar.config().frame_period_s).floor().max(0.0) as usize
    }

    /// Turntable angle at time `t`, rad (0 when it is off at that time).
    pub fn turntable_angle(&self, t: f64) -> f64 {
        match &self.turntable {
            Some(tt) if self.turntable_on(self.frame_of_time(t)) => tt.angle_rad(t),
            _ => 0.0,
        }
    }

    /// Radar pose at time `t`: vehicle ∘ turntable rotation ∘ mounting offset.
    pub fn radar_pose(&self, t: f64) -> Pose2 {
        let vehicle = self.trajectory.at(t).pose;
        // The turntable's axis sits at the mount; parked, it faces forward.
        let arm = if self.turntable.is_some() { self.turntable_spec.arm_m } else { 0.0 };
        vehicle.compose(&Pose2::new(MOUNT_OFFSET_M, 0.0, self.turntable_angle(t))).compose(&Pose2::new(arm, 0.0, 0.0))
    }

    /// Ground truth of frame `k`.
    pub fn truth(&self, k: usize) -> FrameTruth {
        let t = k as f64 * self.radar.config().frame_period_s;
        let m = self.trajectory.at(t);
        FrameTruth {
            index: k,
            t_s: t,
            vehicle: m.pose,
            radar: self.radar_pose(t),
            turntable_rad: self.turntable_angle(t),
            turntable_on: self.turntable.is_some() && self.turntable_on(k),
            pass: m.lap,
            speed_m_per_s: m.speed_m_per_s,
            route_s_m: m.s_m,
        }
    }

    /// What the radar sees in frame `k`: the echoes at mid-frame.
    pub fn echoes(&self, k: usize) -> (Vec<Echo>, f64) {
        let cfg = self.radar.config();
        let t0 = k as f64 * cfg.frame_period_s;
        let t_ref = t0 + cfg.active_frame_time_s() / 2.0;
        let pass = self.trajectory.at(t0).lap.min(self.parked.len() - 1);
        let mut movers = Vec::new();
        for m in &self.movers {
            m.scatterers(t_ref, &mut movers);
        }
        let sets = [&self.world.objects, &self.parked[pass]];
        let view = SceneView { sets: &sets, movers: &movers };
        let mut echoes = Vec::new();
        self.radar.echoes(&view, &self.radar_pose(t_ref), &mut echoes);
        (echoes, t_ref)
    }

    /// Simulate frame `k` into `frame` (deterministic in `k`).
    pub fn simulate_frame(&self, k: usize, frame: &mut RawFrame) {
        let (echoes, t_ref) = self.echoes(k);
        let t0 = k as f64 * self.radar.config().frame_period_s;
        let pose_at = |t: f64| self.radar_pose(t);
        self.radar.synthesize(&echoes, &pose_at, t0, t_ref, cell_seed(self.spec.seed, k as i32, 3, 0x401), frame);
    }

    /// The turntable as its encoder reports it: (time s, angle degrees) at `rate_hz`, with
    /// 0.1° RMS noise and 12-bit (0.088°) quantisation; empty without a turntable.
    pub fn turntable_log(&self, rate_hz: f64) -> Vec<(f64, f64)> {
        if self.turntable.is_none() || rate_hz.is_nan() || rate_hz <= 0.0 {
            return Vec::new();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cell_seed(self.spec.seed, 4, 0, 0x10));
        let step = 360.0 / 4096.0;
        let duration = self.frames as f64 * self.radar.config().frame_period_s;
        let mut t = rng.random_range(0.0..1.0 / rate_hz);
        let mut log = Vec::new();
        while t < duration {
            let noise: f64 = StandardNormal.sample(&mut rng);
            let deg = self.turntable_angle(t).to_degrees() + 0.1 * noise;
            log.push((t, (deg / step).round() * step));
            t += 1.0 / rate_hz;
        }
        log
    }

    /// Lateral offset (m) and heading difference (degrees) of frame `k` from the map pass at
    /// the same place on the route (the map frame nearest in arc length; position alone would
    /// pair frames of streets driven in both directions).
    pub fn offset_from_map(&self, k: usize, map_frames: &[FrameTruth]) -> (f64, f64) {
        let q = self.truth(k);
        let nearest = map_frames
            .iter()
            .min_by(|a, b| (a.route_s_m - q.route_s_m).abs().total_cmp(&(b.route_s_m - q.route_s_m).abs()));
        match nearest {
            Some(m) => (
                m.vehicle.position().distance(q.vehicle.position()),
                wrap_angle(q.vehicle.yaw_rad - m.vehicle.yaw_rad).abs().to_degrees(),
            ),
            None => (0.0, 0.0),
        }
    }
}

/// Parked cars for each pass: the map pass fills each slot with probability 0.65; each later
/// pass keeps a slot as it was (the same car, parked the same way) with probability 0.7 and
/// redraws it otherwise.
fn parked_cars(world: &World, passes: usize, seed: u64) -> Vec<ObjectSet> {
    let mut rng = ChaCha8Rng::seed_from_u64(cell_seed(seed, 5, 0, 0xCA5));
    // Per slot: occupied, and the epoch that seeds the car's jitter, RCS and phases.
    let mut state: Vec<(bool, u32)> = world.slots.iter().map(|_| (rng.random_bool(0.65), 0)).collect();
    let mut sets = Vec::with_capacity(passes);
    for pass in 0..passes {
        if pass > 0 {
            for (occupied, epoch) in state.iter_mut() {
                if !rng.random_bool(0.7) {
                    *occupied = rng.random_bool(0.65);
                    *epoch = pass as u32;
                }
            }
        }
        let mut set = ObjectSet::default();
        for (i, (slot, &(occupied, epoch))) in world.slots.iter().zip(&state).enumerate() {
            if occupied {
                let mut b = Builder::new(cell_seed(seed, i as i32, epoch as i32, 0xCA6));
                let jitter = DVec2::new(b.rng.random_range(-0.3..0.3), b.rng.random_range(-0.2..0.2));
                let yaw = slot.yaw_rad + b.rng.random_range(-0.05..0.05);
                b.car(slot.centre + jitter, yaw, Kind::ParkedCar);
                set.extend(&b.set);
            }
        }
        set.index();
        sets.push(set);
    }
    sets
}

/// People on the pavements and cars on the road along the path.
fn movers(world: &World, path: &Path, seed: u64) -> Vec<Mover> {
    let mut rng = ChaCha8Rng::seed_from_u64(cell_seed(seed, 7, 0, 0x30E));
    let len = path.length();
    let (people, cars) = match world.area {
        Area::Campus => (len / 25.0, len / 200.0),
        Area::City => (len / 30.0, len / 50.0),
        Area::Parking => (len / 60.0, len / 150.0),
    };
    let mut out = Vec::new();
    for (count, car) in [(people, false), (cars, true)] {
        let n = count.round() as usize;
        for _ in 0..n {
            let s = rng.random_range(0.0..len);
            let (p, t) = path.at(s);
            let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let normal = DVec2::new(-t.y, t.x);
            // Cars in the lane beside the route's corridor (which hard revisits fill up to 3 m
            // off the centreline), people on the pavement beyond the kerb.
            let (offset, speed, span) = if car {
                (side * rng.random_range(4.3..5.0), rng.random_range(3.0..8.0), rng.random_range(40.0..120.0))
            } else {
                (side * rng.random_range(9.0..11.0), rng.random_range(0.8..1.6), rng.random_range(10.0..40.0))
            };
            let a = p + normal * offset - t * span / 2.0;
            out.push(Mover {
                a,
                b: a + t * span,
                speed,
                t_offset: rng.random_range(0.0..1000.0),
                car,
                phase: rng.random_range(0.0..std::f32::consts::TAU),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::areas::{parking_route, street_grid};

    #[test]
    fn kept_parking_slots_hold_the_same_car_on_the_next_pass() {
        let grid = street_grid(Area::Parking);
        let route = Path::rounded(&parking_route(0).waypoints(&grid), 4.0).waypoints_between(0.0, 30.0);
        let world = areas::generate(Area::Parking, 3, &[route]);
        let sets = parked_cars(&world, 2, 9);
        let cars = |s: &ObjectSet| {
            let mut v: Vec<(i64, i64)> =
                s.scatterers.iter().map(|p| ((p.position.x * 1e6) as i64, (p.position.y * 1e6) as i64)).collect();
            v.sort_unstable();
            v
        };
        let (a, b) = (cars(&sets[0]), cars(&sets[1]));
        let common = a.iter().filter(|p| b.binary_search(p).is_ok()).count();
        // About 70 % of slots keep their state; kept cars are identical down to the scatterer.
        let share = common as f64 / a.len().max(1) as f64;
        assert!(share > 0.5 && share < 0.95, "shared scatterers {share}");
    }
}
