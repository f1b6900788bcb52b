//! The e-puck robot: differential-drive kinematics with wheel slip, motor primitives and
//! the geometry of its eight distance sensors.
//!
//! Units are cm, s and rad; headings are counter-clockwise from +x. Nothing here knows
//! about the arena: [`Sensors::read`] takes the ray caster as a closure.

use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

/// A robot pose in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Centre, cm east of the arena centre.
    pub x: f64,
    /// Centre, cm north of the arena centre.
    pub y: f64,
    /// Heading, rad counter-clockwise from +x (not wrapped).
    pub theta: f64,
}

impl Pose {
    /// A pose from centre and heading in radians.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose { x, y, theta }
    }
}

/// The four motor primitives of the paper (one primitive = one decision).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    /// Both wheels at full primitive speed.
    Forward,
    /// Left wheel at half speed: an arc to the left (counter-clockwise).
    Left,
    /// Right wheel at half speed: an arc to the right (clockwise).
    Right,
    /// Both wheels at half speed; used only for the forced cue steps.
    SlowForward,
}

/// Wheel speeds in motor steps per second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSpeeds {
    /// Left wheel, steps/s.
    pub left: f64,
    /// Right wheel, steps/s.
    pub right: f64,
}

/// Physical parameters of the robot and its primitives.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `body_radius` | 3.5 | > 0 | radius of the disc used for collisions, cm |
/// | `wheel_radius` | 2.05 | > 0 | cm |
/// | `axle` | 5.2 | > 0 | distance between the wheels, cm |
/// | `steps_per_rev` | 1000 | > 0 | motor steps per wheel revolution |
/// | `sub_steps` | 11 | ≥ 1 | integration sub-steps per primitive |
/// | `sub_step_seconds` | 0.064 | > 0 | length of one sub-step, s |
/// | `slip` | 0.1 | [0, 1) | each wheel's speed × (1 + U(−slip, slip)) per sub-step; 0 = off |
/// | `forward` | (500, 500) | finite | wheel speeds of [`Primitive::Forward`], steps/s |
/// | `left` | (250, 500) | finite | [`Primitive::Left`] |
/// | `right` | (500, 250) | finite | [`Primitive::Right`] |
/// | `slow_forward` | (250, 250) | finite | [`Primitive::SlowForward`] |
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    /// Collision disc radius, cm.
    pub body_radius: f64,
    /// Wheel radius, cm.
    pub wheel_radius: f64,
    /// Axle length (wheel separation), cm.
    pub axle: f64,
    /// Motor steps per wheel revolution.
    pub steps_per_rev: f64,
    /// Sub-steps per primitive.
    pub sub_steps: usize,
    /// Duration of one sub-step, s.
    pub sub_step_seconds: f64,
    /// Relative wheel-slip amplitude (0 disables slip and draws no randomness).
    pub slip: f64,
    /// Wheel speeds of the forward primitive.
    pub forward: WheelSpeeds,
    /// Wheel speeds of the left primitive.
    pub left: WheelSpeeds,
    /// Wheel speeds of the right primitive.
    pub right: WheelSpeeds,
    /// Wheel speeds of the slow-forward (cue-period) primitive.
    pub slow_forward: WheelSpeeds,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            body_radius: 3.5,
            wheel_radius: 2.05,
            axle: 5.2,
            steps_per_rev: 1000.0,
            sub_steps: 11,
            sub_step_seconds: 0.064,
            slip: 0.1,
            forward: WheelSpeeds {
                left: 500.0,
                right: 500.0,
            },
            left: WheelSpeeds {
                left: 250.0,
                right: 500.0,
            },
            right: WheelSpeeds {
                left: 500.0,
                right: 250.0,
            },
            slow_forward: WheelSpeeds {
                left: 250.0,
                right: 250.0,
            },
        }
    }
}

impl RobotConfig {
    /// Checks every field against the range in the table above.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> resq::Result<()> {
        positive("robot.body_radius", self.body_radius)?;
        positive("robot.wheel_radius", self.wheel_radius)?;
        positive("robot.axle", self.axle)?;
        positive("robot.steps_per_rev", self.steps_per_rev)?;
        positive("robot.sub_step_seconds", self.sub_step_seconds)?;
        if self.sub_steps == 0 {
            return Err(invalid("robot.sub_steps", 0.0, "≥ 1"));
        }
        if !(0.0..1.0).contains(&self.slip) {
            return Err(invalid("robot.slip", self.slip, "in [0, 1)"));
        }
        for (name, s) in [
            ("robot.forward", self.forward),
            ("robot.left", self.left),
            ("robot.right", self.right),
            ("robot.slow_forward", self.slow_forward),
        ] {
            for v in [s.left, s.right] {
                if !v.is_finite() {
                    return Err(invalid(name, v, "finite wheel speeds"));
                }
            }
        }
        Ok(())
    }

    /// The wheel speeds of `primitive`.
    pub fn speeds(&self, primitive: Primitive) -> WheelSpeeds {
        match primitive {
            Primitive::Forward => self.forward,
            Primitive::Left => self.left,
            Primitive::Right => self.right,
            Primitive::SlowForward => self.slow_forward,
        }
    }

    /// Distance a wheel rolls per motor step, cm.
    pub fn cm_per_step(&self) -> f64 {
        std::f64::consts::TAU * self.wheel_radius / self.steps_per_rev
    }
}

/// `Ok` if `v` is finite and positive, else [`resq::Error::InvalidParameter`].
pub(crate) fn positive(name: &'static str, v: f64) -> resq::Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(name, v, "finite and > 0"))
    }
}

/// [`resq::Error::InvalidParameter`] for `name = v`.
pub(crate) fn invalid(name: &'static str, v: f64, expected: &'static str) -> resq::Error {
    resq::Error::InvalidParameter {
        name,
        value: v.to_string(),
        expected,
    }
}

/// A pose together with the cosine and sine of its heading, so that integration and ray
/// casting need no trigonometric calls per sub-step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematic {
    /// The pose.
    pub pose: Pose,
    /// `cos(pose.theta)`.
    pub cos: f64,
    /// `sin(pose.theta)`.
    pub sin: f64,
}

impl Kinematic {
    /// Wraps `pose`, computing its heading's cosine and sine once.
    pub fn new(pose: Pose) -> Self {
        let (sin, cos) = pose.theta.sin_cos();
        Kinematic { pose, cos, sin }
    }

    /// Recomputes cosine and sine from the heading (removes rounding drift of the
    /// incremental rotation; called once per decision).
    pub fn renormalize(&mut self) {
        let (sin, cos) = self.pose.theta.sin_cos();
        self.cos = cos;
        self.sin = sin;
    }
}

/// Differential-drive kinematics built from a validated [`RobotConfig`].
#[derive(Debug, Clone)]
pub struct Drive {
    cm_per_step: f64,
    axle: f64,
    dt: f64,
    slip: f64,
}

impl Drive {
    /// Precomputes the constants of `config` (assumed validated).
    pub fn new(config: &RobotConfig) -> Self {
        Drive {
            cm_per_step: config.cm_per_step(),
            axle: config.axle,
            dt: config.sub_step_seconds,
            slip: config.slip,
        }
    }

    /// The commanded speeds with slip applied: each wheel × (1 + U(−slip, slip)). With
    /// `slip == 0` or no generator, the speeds are returned unchanged and nothing is drawn.
    #[inline]
    pub fn slipped(&self, speeds: WheelSpeeds, rng: Option<&mut (dyn Rng + '_)>) -> WheelSpeeds {
        match rng {
            Some(rng) if self.slip > 0.0 => WheelSpeeds {
                left: speeds.left * (1.0 + rng.random_range(-self.slip..self.slip)),
                right: speeds.right * (1.0 + rng.random_range(-self.slip..self.slip)),
            },
            _ => speeds,
        }
    }

    /// Advances `state` by one sub-step at constant wheel speeds along the exact arc.
    #[inline]
    pub fn sub_step(&self, state: &mut Kinematic, speeds: WheelSpeeds) {
        let vl = speeds.left * self.cm_per_step;
        let vr = speeds.right * self.cm_per_step;
        let dist = 0.5 * (vl + vr) * self.dt;
        let a = (vr - vl) / self.axle * self.dt;
        let (sinc, versinc, cos_a, sin_a) = arc_terms(a);
        // Displacement in the robot frame: R·sin a forward, R·(1 − cos a) to the left,
        // R = dist / a; written with sinc-like terms so that a → 0 needs no branch.
        let fwd = dist * sinc;
        let lat = dist * versinc;
        let (c, s) = (state.cos, state.sin);
        state.pose.x += c * fwd - s * lat;
        state.pose.y += s * fwd + c * lat;
        state.pose.theta += a;
        state.cos = c * cos_a - s * sin_a;
        state.sin = s * cos_a + c * sin_a;
    }
}

/// `(sin a / a, (1 − cos a) / a, cos a, sin a)`, by Taylor series for the small angles of
/// one sub-step (|a| ≤ 0.2 rad: error < 1e-13) and by `sin_cos` otherwise.
#[inline]
fn arc_terms(a: f64) -> (f64, f64, f64, f64) {
    if a.abs() <= 0.2 {
        let a2 = a * a;
        let sinc = 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0)));
        let versinc = a / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0)));
        let cos = 1.0 - a2 / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0)));
        (sinc, versinc, cos, a * sinc)
    } else {
        let (sin, cos) = a.sin_cos();
        (sin / a, (1.0 - cos) / a, cos, sin)
    }
}

/// Where the eight distance sensors sit and look.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum SensorLayout {
    /// The standard e-puck ring ps0…ps7: directions −17.2°, −45.9°, −90°, −151.5°,
    /// +151.2°, +90°, +45.8°, +17.1°, origins on the body at angles −18.4°, −48.7°, −90°,
    /// −153.4°, +153.4°, +90°, +48.7°, +18.4°.
    #[default]
    EPuck,
    /// A frontal fan: directions −11.25°, −33.75°, −56.25°, −78.75°, +78.75°, +56.25°,
    /// +33.75°, +11.25° (same right-then-left order as the ring), each ray starting on the
    /// body on its own bearing (origin angle = direction), as a radially mounted sensor.
    FrontalFan,
}

impl SensorLayout {
    /// `(direction, origin angle)` of each sensor in degrees, robot frame, CCW from
    /// forward.
    pub fn angles_deg(self) -> [(f64, f64); 8] {
        match self {
            SensorLayout::EPuck => [
                (-17.2, -18.4),
                (-45.9, -48.7),
                (-90.0, -90.0),
                (-151.5, -153.4),
                (151.2, 153.4),
                (90.0, 90.0),
                (45.8, 48.7),
                (17.1, 18.4),
            ],
            SensorLayout::FrontalFan => {
                [-11.25, -33.75, -56.25, -78.75, 78.75, 56.25, 33.75, 11.25].map(|d| (d, d))
            }
        }
    }
}

/// Sensor parameters.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `layout` | `EPuck` | — | ray directions and origins |
/// | `origin_radius` | 3.3 | ≥ 0 | distance of each ray origin from the robot centre, cm |
/// | `range` | 30 | > 0 | readings are clipped to [0, range], cm |
/// | `noise_std` | 3 | ≥ 0 | std of the Gaussian added to the true distance, cm; 0 = off |
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Ray layout.
    pub layout: SensorLayout,
    /// Radius of the ray origins on the body, cm.
    pub origin_radius: f64,
    /// Maximum reading, cm.
    pub range: f64,
    /// Standard deviation of the reading noise, cm (0 draws no randomness).
    pub noise_std: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            layout: SensorLayout::EPuck,
            origin_radius: 3.3,
            range: 30.0,
            noise_std: 3.0,
        }
    }
}

impl SensorConfig {
    /// Checks every field against the range in the table above.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> resq::Result<()> {
        if !(self.origin_radius.is_finite() && self.origin_radius >= 0.0) {
            return Err(invalid(
                "sensors.origin_radius",
                self.origin_radius,
                "finite and ≥ 0",
            ));
        }
        positive("sensors.range", self.range)?;
        if !(self.noise_std.is_finite() && self.noise_std >= 0.0) {
            return Err(invalid(
                "sensors.noise_std",
                self.noise_std,
                "finite and ≥ 0",
            ));
        }
        Ok(())
    }
}

/// Number of distance sensors.
pub const NUM_SENSORS: usize = 8;

/// The sensor ring with its directions precomputed (robot frame).
#[derive(Debug, Clone)]
pub struct Sensors {
    /// Per sensor: origin offset (forward, left) and unit direction (forward, left).
    rays: [[f64; 4]; NUM_SENSORS],
    range: f64,
    noise_std: f64,
}

impl Sensors {
    /// Precomputes the ray geometry of `config` (assumed validated).
    pub fn new(config: &SensorConfig) -> Self {
        let rays = config.layout.angles_deg().map(|(dir, origin)| {
            let (so, co) = origin.to_radians().sin_cos();
            let (sd, cd) = dir.to_radians().sin_cos();
            [config.origin_radius * co, config.origin_radius * so, cd, sd]
        });
        Sensors {
            rays,
            range: config.range,
            noise_std: config.noise_std,
        }
    }

    /// Maximum reading, cm.
    pub fn range(&self) -> f64 {
        self.range
    }

    /// Casts the eight rays from `state` and writes their true (noise-free, unclipped)
    /// distances into `out`. `cast(ox, oy, dx, dy)` returns the distance from origin
    /// `(ox, oy)` along unit direction `(dx, dy)` to the first surface.
    #[inline]
    pub fn true_distances(
        &self,
        state: &Kinematic,
        cast: impl Fn(f64, f64, f64, f64) -> f64,
        out: &mut [f64; NUM_SENSORS],
    ) {
        let (c, s) = (state.cos, state.sin);
        for (d, &[of, ol, df, dl]) in out.iter_mut().zip(&self.rays) {
            let ox = state.pose.x + c * of - s * ol;
            let oy = state.pose.y + s * of + c * ol;
            *d = cast(ox, oy, c * df - s * dl, s * df + c * dl);
        }
    }

    /// Turns true distances into readings in place: `clip(d + N(0, noise_std), 0, range)`.
    /// Draws 8 normals from `rng` when noise is on and a generator is given.
    #[inline]
    pub fn add_noise(&self, distances: &mut [f64; NUM_SENSORS], rng: Option<&mut (dyn Rng + '_)>) {
        match rng {
            Some(rng) if self.noise_std > 0.0 => {
                for d in distances.iter_mut() {
                    let n: f64 = StandardNormal.sample(rng);
                    *d = (*d + self.noise_std * n).clamp(0.0, self.range);
                }
            }
            _ => {
                for d in distances.iter_mut() {
                    *d = d.clamp(0.0, self.range);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        drive: &Drive,
        cfg: &RobotConfig,
        p: Primitive,
        mut rng: Option<&mut dyn Rng>,
    ) -> Kinematic {
        let mut k = Kinematic::new(Pose::new(0.0, 0.0, 0.0));
        for _ in 0..cfg.sub_steps {
            let sp = drive.slipped(cfg.speeds(p), rng.as_deref_mut());
            drive.sub_step(&mut k, sp);
        }
        k
    }

    #[test]
    fn forward_primitive_covers_4_53_cm() {
        let cfg = RobotConfig {
            slip: 0.0,
            ..RobotConfig::default()
        };
        let k = run(&Drive::new(&cfg), &cfg, Primitive::Forward, None);
        assert!((k.pose.x - 4.534).abs() < 0.005, "{:?}", k.pose);
        assert!(k.pose.y.abs() < 1e-12 && k.pose.theta.abs() < 1e-12);
        let slow = run(&Drive::new(&cfg), &cfg, Primitive::SlowForward, None);
        assert!((slow.pose.x - k.pose.x / 2.0).abs() < 1e-12);
    }

    #[test]
    fn turns_are_24_98_degrees_on_a_7_8_cm_radius() {
        let cfg = RobotConfig {
            slip: 0.0,
            ..RobotConfig::default()
        };
        let drive = Drive::new(&cfg);
        for (p, sign) in [(Primitive::Left, 1.0), (Primitive::Right, -1.0)] {
            let k = run(&drive, &cfg, p, None);
            let deg = k.pose.theta.to_degrees();
            assert!((deg - sign * 24.98).abs() < 0.01, "{p:?}: {deg}");
            // The arc's centre is at (0, ±R): the end point is at distance R from it.
            let r = (k.pose.x.powi(2) + (k.pose.y - sign * 7.8).powi(2)).sqrt();
            assert!((r - 7.8).abs() < 1e-9, "{p:?}: radius {r}");
            assert!((k.pose.x - 7.8 * k.pose.theta.abs().sin()).abs() < 1e-9);
            // Incremental cos/sin stayed on the heading.
            assert!((k.cos - k.pose.theta.cos()).abs() < 1e-14);
            assert!((k.sin - k.pose.theta.sin()).abs() < 1e-14);
        }
    }

    #[test]
    fn arc_terms_match_libm() {
        for a in [-0.2, -0.05, -1e-9, 0.0, 1e-7, 0.03, 0.19999, 0.2, 0.5, -2.0] {
            let (sinc, vers, cos, sin) = arc_terms(a);
            let (s, c) = f64::sin_cos(a);
            assert!((cos - c).abs() < 1e-13 && (sin - s).abs() < 1e-13, "{a}");
            // (1 − cos a)/a from libm cancels catastrophically for tiny a: use a/2 there.
            let vers_ref = if a.abs() < 1e-3 {
                a / 2.0
            } else {
                (1.0 - c) / a
            };
            let sinc_ref = if a == 0.0 { 1.0 } else { s / a };
            assert!(
                (sinc - sinc_ref).abs() < 1e-13 && (vers - vers_ref).abs() < 1e-12,
                "{a}"
            );
        }
    }

    #[test]
    fn slip_is_unbiased_and_spreads() {
        let cfg = RobotConfig::default();
        let drive = Drive::new(&cfg);
        let mut rng = resq::seeded_rng(1);
        let n = 4000;
        let dists: Vec<f64> = (0..n)
            .map(|_| {
                let k = run(&drive, &cfg, Primitive::Forward, Some(&mut rng));
                k.pose.x.hypot(k.pose.y)
            })
            .collect();
        let mean = dists.iter().sum::<f64>() / n as f64;
        let std = (dists.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((mean - 4.534).abs() < 0.01, "mean {mean}");
        // Per sub-step the speed spread is 0.1/√3 ≈ 5.8 %, over 11 sub-steps ≈ 1.2 % of
        // 4.53 cm per wheel: ≈ 0.04 cm for the mean of both.
        assert!(std > 0.02 && std < 0.08, "std {std}");
    }

    #[test]
    fn zero_slip_draws_nothing() {
        let cfg = RobotConfig {
            slip: 0.0,
            ..RobotConfig::default()
        };
        let drive = Drive::new(&cfg);
        let mut rng = resq::seeded_rng(3);
        let a = run(&drive, &cfg, Primitive::Left, Some(&mut rng));
        let b = run(&drive, &cfg, Primitive::Left, None);
        assert_eq!(a, b);
        assert_eq!(rng.random::<u64>(), resq::seeded_rng(3).random::<u64>());
    }

    #[test]
    fn config_validation_names_the_field() {
        let bad = RobotConfig {
            slip: 1.0,
            ..RobotConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(resq::Error::InvalidParameter {
                name: "robot.slip",
                ..
            })
        ));
        let bad = SensorConfig {
            range: 0.0,
            ..SensorConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(resq::Error::InvalidParameter {
                name: "sensors.range",
                ..
            })
        ));
        assert!(
            RobotConfig::default().validate().is_ok() && SensorConfig::default().validate().is_ok()
        );
    }

    #[test]
    fn sensor_geometry_points_where_the_table_says() {
        let sensors = Sensors::new(&SensorConfig::default());
        let k = Kinematic::new(Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2));
        let mut out = [0.0; NUM_SENSORS];
        // Report the direction angle and origin via the closure.
        let dirs = std::cell::RefCell::new(Vec::new());
        sensors.true_distances(
            &k,
            |ox, oy, dx, dy| {
                dirs.borrow_mut().push((ox, oy, dy.atan2(dx).to_degrees()));
                0.0
            },
            &mut out,
        );
        let dirs = dirs.into_inner();
        // Sensor 2 looks right (−90° from north = east), origin 3.3 cm east of the centre.
        let (ox, oy, d) = dirs[2];
        assert!((ox - 4.3).abs() < 1e-12 && (oy - 2.0).abs() < 1e-12 && d.abs() < 1e-9);
        // Sensor 7 looks 17.1° left of north.
        assert!((dirs[7].2 - (90.0 + 17.1)).abs() < 1e-9);
        for &(ox, oy, _) in &dirs {
            assert!(((ox - 1.0).hypot(oy - 2.0) - 3.3).abs() < 1e-12);
        }
    }
}
