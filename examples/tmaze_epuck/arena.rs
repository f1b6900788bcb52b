//! The T-maze arena: walls, the central obstacle, start and goal boxes, collisions, ray
//! casting and the passing-side rule (DESIGN.md §4, "Arena" and "Episode").
//!
//! Units are cm; the origin is the arena centre, x east, y north.

/// An axis-aligned rectangle `[x_min, x_max] × [y_min, y_max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// West edge.
    pub x_min: f64,
    /// East edge.
    pub x_max: f64,
    /// South edge.
    pub y_min: f64,
    /// North edge.
    pub y_max: f64,
}

impl Rect {
    /// The rectangle `[x_min, x_max] × [y_min, y_max]`.
    pub const fn new(x_min: f64, x_max: f64, y_min: f64, y_max: f64) -> Self {
        Rect {
            x_min,
            x_max,
            y_min,
            y_max,
        }
    }

    /// Whether `(x, y)` lies in the closed rectangle.
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.x_min..=self.x_max).contains(&x) && (self.y_min..=self.y_max).contains(&y)
    }

    /// Squared distance from `(x, y)` to the nearest point of the rectangle (0 inside):
    /// the rounded-corner distance a disc test needs.
    #[inline]
    pub fn distance_sq(&self, x: f64, y: f64) -> f64 {
        let dx = (self.x_min - x).max(0.0).max(x - self.x_max);
        let dy = (self.y_min - y).max(0.0).max(y - self.y_max);
        dx * dx + dy * dy
    }

    /// Whether `r` lies inside `self` (edges may touch).
    pub fn encloses(&self, r: &Rect) -> bool {
        r.x_min >= self.x_min
            && r.x_max <= self.x_max
            && r.y_min >= self.y_min
            && r.y_max <= self.y_max
    }

    /// Whether the edges are finite and ordered (`min < max`).
    pub fn is_valid(&self) -> bool {
        [self.x_min, self.x_max, self.y_min, self.y_max]
            .iter()
            .all(|v| v.is_finite())
            && self.x_min < self.x_max
            && self.y_min < self.y_max
    }

    /// Distance along unit direction `(dx, dy)` from `(ox, oy)` to where the ray enters
    /// the rectangle (0 if it starts inside, `f64::INFINITY` if it misses). Slab method.
    #[inline]
    pub fn ray_entry(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> f64 {
        let (mut t_near, mut t_far) = (0.0_f64, f64::INFINITY);
        for (o, d, lo, hi) in [
            (ox, dx, self.x_min, self.x_max),
            (oy, dy, self.y_min, self.y_max),
        ] {
            if d == 0.0 {
                if o < lo || o > hi {
                    return f64::INFINITY;
                }
            } else {
                let inv = 1.0 / d;
                let (t0, t1) = ((lo - o) * inv, (hi - o) * inv);
                let (t0, t1) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
                t_near = t_near.max(t0);
                t_far = t_far.min(t1);
            }
        }
        if t_near <= t_far {
            t_near
        } else {
            f64::INFINITY
        }
    }

    /// Distance along unit direction `(dx, dy)` from `(ox, oy)` to where the ray leaves
    /// the rectangle from inside (0 if the origin is already outside in that direction).
    #[inline]
    pub fn ray_exit(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> f64 {
        let tx = if dx > 0.0 {
            (self.x_max - ox) / dx
        } else if dx < 0.0 {
            (self.x_min - ox) / dx
        } else {
            f64::INFINITY
        };
        let ty = if dy > 0.0 {
            (self.y_max - oy) / dy
        } else if dy < 0.0 {
            (self.y_min - oy) / dy
        } else {
            f64::INFINITY
        };
        tx.min(ty).max(0.0)
    }
}

/// A side of the obstacle, also used for the cue: `Left` is +x (the robot's left at the
/// start, facing south), cue +1; `Right` is −x, cue −1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// +x, east; cue c = +1.
    Left,
    /// −x, west; cue c = −1.
    Right,
}

impl Side {
    /// `+1.0` for `Left`, `−1.0` for `Right` (the cue value c).
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }

    /// The other side.
    pub fn opposite(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    /// `"left"` or `"right"`, for logs and CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// The arena geometry. `Default` is the paper's arena.
///
/// | field | default | meaning |
/// |---|---|---|
/// | `interior` | x ∈ [−50, 50], y ∈ [−60, 60] | free space inside the outer walls |
/// | `obstacle` | x ∈ [−20, 20], y ∈ [−10, 10] | the solid central block |
/// | `start` | x ∈ [−3, 3], y ∈ [42, 48] | where the robot centre starts, uniform |
/// | `goal` | x ∈ [−15, 15], y ∈ [−60, −40] | the robot centre must enter it |
#[derive(Debug, Clone, PartialEq)]
pub struct Arena {
    /// Inside of the outer walls.
    pub interior: Rect,
    /// The central obstacle.
    pub obstacle: Rect,
    /// Start box for the robot centre.
    pub start: Rect,
    /// Goal box for the robot centre.
    pub goal: Rect,
}

impl Default for Arena {
    fn default() -> Self {
        Arena {
            interior: Rect::new(-50.0, 50.0, -60.0, 60.0),
            obstacle: Rect::new(-20.0, 20.0, -10.0, 10.0),
            start: Rect::new(-3.0, 3.0, 42.0, 48.0),
            goal: Rect::new(-15.0, 15.0, -60.0, -40.0),
        }
    }
}

impl Arena {
    /// Checks that every rectangle is valid and that obstacle, start and goal lie inside
    /// the interior.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] naming the first bad rectangle.
    pub fn validate(&self) -> resq::Result<()> {
        for (name, r) in [
            ("arena.interior", &self.interior),
            ("arena.obstacle", &self.obstacle),
            ("arena.start", &self.start),
            ("arena.goal", &self.goal),
        ] {
            if !r.is_valid() {
                return Err(bad_rect(name, r, "finite edges with min < max"));
            }
            if name != "arena.interior" && !self.interior.encloses(r) {
                return Err(bad_rect(name, r, "inside arena.interior"));
            }
        }
        Ok(())
    }

    /// Whether a disc of radius `r` centred at `(x, y)` overlaps a wall or the obstacle
    /// (touching is not overlapping).
    #[inline]
    pub fn collides(&self, x: f64, y: f64, r: f64) -> bool {
        let w = &self.interior;
        x - r < w.x_min
            || x + r > w.x_max
            || y - r < w.y_min
            || y + r > w.y_max
            || self.obstacle.distance_sq(x, y) < r * r
    }

    /// Distance from `(ox, oy)` along unit direction `(dx, dy)` to the first wall or
    /// obstacle surface (0 if the origin is inside a solid).
    #[inline]
    pub fn ray_distance(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> f64 {
        self.interior
            .ray_exit(ox, oy, dx, dy)
            .min(self.obstacle.ray_entry(ox, oy, dx, dy))
    }

    /// The passing side seen from `(x, y)`: `Some(sign(x))` while the point is inside the
    /// obstacle's y-band, `None` outside it (and at x = 0 exactly).
    #[inline]
    pub fn band_side(&self, x: f64, y: f64) -> Option<Side> {
        if (self.obstacle.y_min..=self.obstacle.y_max).contains(&y) {
            if x > 0.0 {
                Some(Side::Left)
            } else if x < 0.0 {
                Some(Side::Right)
            } else {
                None
            }
        } else {
            None
        }
    }

    /// Whether the robot centre `(x, y)` is in the goal box.
    #[inline]
    pub fn in_goal(&self, x: f64, y: f64) -> bool {
        self.goal.contains(x, y)
    }
}

fn bad_rect(name: &'static str, r: &Rect, expected: &'static str) -> resq::Error {
    resq::Error::InvalidParameter {
        name,
        value: format!(
            "x ∈ [{}, {}], y ∈ [{}, {}]",
            r.x_min, r.x_max, r.y_min, r.y_max
        ),
        expected,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 3.5;

    fn dir(deg: f64) -> (f64, f64) {
        let (s, c) = f64::to_radians(deg).sin_cos();
        (c, s)
    }

    #[test]
    fn walls_collide_only_on_overlap() {
        let a = Arena::default();
        assert!(!a.collides(0.0, 45.0, R));
        assert!(!a.collides(46.5, 30.0, R)); // touching the east wall
        assert!(a.collides(46.51, 30.0, R));
        assert!(a.collides(-46.6, 30.0, R));
        assert!(a.collides(0.0, 56.6, R));
        assert!(a.collides(0.0, -56.6, R));
        assert!(!a.collides(-46.4, -56.4, R)); // near the corner, clear of both walls
    }

    #[test]
    fn obstacle_corners_use_the_rounded_distance() {
        let a = Arena::default();
        // Faces.
        assert!(a.collides(23.4, 0.0, R) && !a.collides(23.6, 0.0, R));
        assert!(a.collides(0.0, -13.4, R) && !a.collides(0.0, -13.6, R));
        // Corner (20, 10): along the diagonal the disc clears it at distance 3.5, although
        // both axis distances (2.6) are below 3.5.
        let d = 3.6 / 2f64.sqrt();
        assert!(!a.collides(20.0 + d, 10.0 + d, R));
        let d = 3.4 / 2f64.sqrt();
        assert!(a.collides(20.0 + d, 10.0 + d, R));
        assert!(a.collides(-20.0 - d, -10.0 - d, R));
        // A box test would wrongly collide here.
        assert!(!a.collides(22.6, 12.6, R));
        // Inside the obstacle.
        assert!(a.collides(0.0, 0.0, R));
    }

    #[test]
    fn rays_hit_walls_and_obstacle_at_hand_computed_distances() {
        let a = Arena::default();
        let (dx, dy) = dir(-90.0);
        // From (0, 45) south: obstacle top face at y = 10.
        assert!((a.ray_distance(0.0, 45.0, dx, dy) - 35.0).abs() < 1e-12);
        // From (35, 45) south: past the obstacle, to the south wall at y = −60.
        assert!((a.ray_distance(35.0, 45.0, dx, dy) - 105.0).abs() < 1e-12);
        // East from (40, 0): east wall at 10 cm.
        let (dx, dy) = dir(0.0);
        assert!((a.ray_distance(40.0, 0.0, dx, dy) - 10.0).abs() < 1e-12);
        // West from (40, 0): obstacle east face at x = 20.
        let (dx, dy) = dir(180.0);
        assert!((a.ray_distance(40.0, 0.0, dx, dy) - 20.0).abs() < 1e-12);
        // 45° south-west from (30, 20): hits the obstacle top at y = 10 after 10√2 cm,
        // at x = 20 — the corner exactly.
        let (dx, dy) = dir(-135.0);
        assert!((a.ray_distance(30.0, 20.0, dx, dy) - 10.0 * 2f64.sqrt()).abs() < 1e-9);
        // 45° north-east from (40, 50): x wall at 10/cos45 = 14.14, y wall at 10/sin45 —
        // the corner.
        let (dx, dy) = dir(45.0);
        assert!((a.ray_distance(40.0, 50.0, dx, dy) - 10.0 * 2f64.sqrt()).abs() < 1e-9);
        // 30° above east from (40, 55): the north wall (5 / sin 30° = 10) before the east
        // wall (10 / cos 30° = 11.5).
        let (dx, dy) = dir(30.0);
        assert!((a.ray_distance(40.0, 55.0, dx, dy) - 10.0).abs() < 1e-9);
        // A ray grazing past the obstacle corner misses it.
        let (dx, dy) = dir(-90.0);
        assert!((a.ray_distance(20.001, 30.0, dx, dy) - 90.0).abs() < 1e-9);
        // Origin inside the obstacle: distance 0.
        assert_eq!(a.ray_distance(0.0, 0.0, dx, dy), 0.0);
    }

    #[test]
    fn passing_side_is_the_sign_of_x_inside_the_band() {
        let a = Arena::default();
        assert_eq!(a.band_side(35.0, 0.0), Some(Side::Left));
        assert_eq!(a.band_side(-35.0, 9.9), Some(Side::Right));
        assert_eq!(a.band_side(-35.0, -10.0), Some(Side::Right));
        assert_eq!(a.band_side(35.0, 10.1), None);
        assert_eq!(a.band_side(35.0, -10.1), None);
        assert_eq!(Side::Left.sign(), 1.0);
        assert_eq!(Side::Left.opposite(), Side::Right);
    }

    #[test]
    fn goal_box_and_validation() {
        let a = Arena::default();
        assert!(a.in_goal(0.0, -50.0) && a.in_goal(15.0, -40.0));
        assert!(!a.in_goal(16.0, -50.0) && !a.in_goal(0.0, -39.0));
        assert!(a.validate().is_ok());
        let bad = Arena {
            goal: Rect::new(-15.0, 15.0, -70.0, -40.0),
            ..Arena::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(resq::Error::InvalidParameter {
                name: "arena.goal",
                ..
            })
        ));
        let bad = Arena {
            obstacle: Rect::new(1.0, -1.0, 0.0, 1.0),
            ..Arena::default()
        };
        assert!(bad.validate().is_err());
    }
}
