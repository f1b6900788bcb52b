//! The arenas: the paper's T-maze (walls, the central obstacle, start and goal boxes) and
//! the K-route lanes; collisions, ray casting and the route-taken (passing-side) rule.
//!
//! Units are cm, x east, y north; the origin is the paper arena's centre, and the middle of
//! the lanes' bottom edge in the K-route arenas.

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

    /// The route index of this side in the paper's two-route arena (left 0, right 1).
    pub fn route(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }

    /// The side of route `route` in the two-route arena (`None` for other indices).
    pub fn from_route(route: usize) -> Option<Side> {
        match route {
            0 => Some(Side::Left),
            1 => Some(Side::Right),
            _ => None,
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

/// The arena geometry. `Default` is the paper's arena; [`Arena::with_routes`] builds the
/// K-route family.
///
/// | field | default | meaning |
/// |---|---|---|
/// | `interior` | x ∈ [−50, 50], y ∈ [−60, 60] | free space inside the outer walls |
/// | `obstacles` | one block, x ∈ [−20, 20], y ∈ [−10, 10] | solid blocks |
/// | `band` | y ∈ [−10, 10] | the y-range in which the route taken is read |
/// | `route_bounds` | [0] | ascending x; route r lies between bounds (east first) |
/// | `start` | x ∈ [−3, 3], y ∈ [42, 48] | where the robot centre starts, uniform |
/// | `goal` | x ∈ [−15, 15], y ∈ [−60, −40] | the robot centre must enter it |
#[derive(Debug, Clone, PartialEq)]
pub struct Arena {
    /// Inside of the outer walls.
    pub interior: Rect,
    /// Solid blocks: the paper's central obstacle, or the K-route dividers and start
    /// corridor walls.
    pub obstacles: Vec<Rect>,
    /// `(y_min, y_max)` of the band in which the route taken is read.
    pub band: (f64, f64),
    /// K − 1 ascending x positions separating the K routes: route 0 is east of all of
    /// them, route K − 1 west of all of them.
    pub route_bounds: Vec<f64>,
    /// Start box for the robot centre.
    pub start: Rect,
    /// Goal box for the robot centre.
    pub goal: Rect,
}

impl Default for Arena {
    fn default() -> Self {
        Arena {
            interior: Rect::new(-50.0, 50.0, -60.0, 60.0),
            obstacles: vec![Rect::new(-20.0, 20.0, -10.0, 10.0)],
            band: (-10.0, 10.0),
            route_bounds: vec![0.0],
            start: Rect::new(-3.0, 3.0, 42.0, 48.0),
            goal: Rect::new(-15.0, 15.0, -60.0, -40.0),
        }
    }
}

/// Lane width of the K-route arenas (K ≥ 3), cm.
pub const LANE_WIDTH: f64 = 16.0;
/// Divider width between lanes, cm.
pub const DIVIDER_WIDTH: f64 = 3.0;
/// Length of the lanes (the band), cm.
pub const LANE_LENGTH: f64 = 24.0;
/// Depth of the goal strip at the bottom of the lanes, cm.
pub const GOAL_DEPTH: f64 = 12.0;
/// Half width of the start corridor, cm.
pub const CORRIDOR_HALF_WIDTH: f64 = 8.0;
/// Length of the start corridor below the start box, cm: the cue's 3 slow steps
/// (6.8 cm) and then at least 5 full-speed decisions (4.5 cm each) before the robot
/// centre leaves it, so every route shares its first 8 decisions.
pub const CORRIDOR_LENGTH: f64 = 34.0;
/// Height of the open room between the corridor exit and the lanes, cm (the same for
/// every K ≥ 3, chosen so that the outer lanes of K = 6 are within 15 % of the inner
/// ones).
pub const ROOM_HEIGHT: f64 = 75.0;

impl Arena {
    /// The arena with `routes` routes: 2 is the paper's ([`Arena::default`]); K ≥ 3 is
    /// K parallel lanes of [`LANE_WIDTH`] between dividers of [`DIVIDER_WIDTH`], all
    /// ending in one goal strip across the bottom; above them an open room of
    /// [`ROOM_HEIGHT`], entered from the start box through a corridor of
    /// [`CORRIDOR_LENGTH`]. The route taken is the lane the robot went down.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] if `routes` is below 2 or above
    /// [`MAX_ROUTES`].
    pub fn with_routes(routes: usize) -> resq::Result<Self> {
        if !(2..=MAX_ROUTES).contains(&routes) {
            return Err(resq::Error::InvalidParameter {
                name: "routes",
                value: routes.to_string(),
                expected: "2 ..= 6",
            });
        }
        if routes == 2 {
            return Ok(Arena::default());
        }
        let k = routes as f64;
        let width = k * LANE_WIDTH + (k - 1.0) * DIVIDER_WIDTH;
        let half = width / 2.0;
        let y_bottom = 0.0;
        let band_top = y_bottom + LANE_LENGTH;
        let exit = band_top + ROOM_HEIGHT;
        let start_centre = exit + CORRIDOR_LENGTH;
        let y_top = start_centre + 8.0;
        let mut obstacles = vec![
            Rect::new(-half, -CORRIDOR_HALF_WIDTH, exit, y_top),
            Rect::new(CORRIDOR_HALF_WIDTH, half, exit, y_top),
        ];
        let mut route_bounds = Vec::with_capacity(routes - 1);
        for i in 1..routes {
            let x = -half + i as f64 * (LANE_WIDTH + DIVIDER_WIDTH) - DIVIDER_WIDTH / 2.0;
            obstacles.push(Rect::new(
                x - DIVIDER_WIDTH / 2.0,
                x + DIVIDER_WIDTH / 2.0,
                y_bottom,
                band_top,
            ));
            route_bounds.push(x);
        }
        Ok(Arena {
            interior: Rect::new(-half, half, y_bottom, y_top),
            obstacles,
            band: (y_bottom, band_top),
            route_bounds,
            start: Rect::new(-3.0, 3.0, start_centre - 3.0, start_centre + 3.0),
            goal: Rect::new(-half, half, y_bottom, y_bottom + GOAL_DEPTH),
        })
    }

    /// Number of routes K.
    pub fn routes(&self) -> usize {
        self.route_bounds.len() + 1
    }

    /// Checks that every rectangle is valid, that obstacles, start and goal lie inside
    /// the interior, and that the band and route bounds are ordered and finite.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> resq::Result<()> {
        let named = [
            ("arena.interior", &self.interior),
            ("arena.start", &self.start),
            ("arena.goal", &self.goal),
        ];
        let obstacles = self.obstacles.iter().map(|r| ("arena.obstacles", r));
        for (name, r) in named.into_iter().chain(obstacles) {
            if !r.is_valid() {
                return Err(bad_rect(name, r, "finite edges with min < max"));
            }
            if name != "arena.interior" && !self.interior.encloses(r) {
                return Err(bad_rect(name, r, "inside arena.interior"));
            }
        }
        let (lo, hi) = self.band;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(resq::Error::InvalidParameter {
                name: "arena.band",
                value: format!("y ∈ [{lo}, {hi}]"),
                expected: "finite with min ≤ max",
            });
        }
        let b = &self.route_bounds;
        if b.is_empty()
            || b.len() >= MAX_ROUTES
            || !b.iter().all(|v| v.is_finite())
            || b.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(resq::Error::InvalidParameter {
                name: "arena.route_bounds",
                value: format!("{b:?}"),
                expected: "1 to 5 finite, strictly ascending x positions",
            });
        }
        Ok(())
    }

    /// Whether a disc of radius `r` centred at `(x, y)` overlaps a wall or an obstacle
    /// (touching is not overlapping).
    #[inline]
    pub fn collides(&self, x: f64, y: f64, r: f64) -> bool {
        let w = &self.interior;
        x - r < w.x_min
            || x + r > w.x_max
            || y - r < w.y_min
            || y + r > w.y_max
            || self.obstacles.iter().any(|o| o.distance_sq(x, y) < r * r)
    }

    /// Distance from `(ox, oy)` along unit direction `(dx, dy)` to the first wall or
    /// obstacle surface (0 if the origin is inside a solid).
    #[inline]
    pub fn ray_distance(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> f64 {
        self.obstacles
            .iter()
            .fold(self.interior.ray_exit(ox, oy, dx, dy), |d, o| {
                d.min(o.ray_entry(ox, oy, dx, dy))
            })
    }

    /// The route seen from `(x, y)`: while the point is inside the band, the index of
    /// the interval of `route_bounds` that holds x (0 east of every bound); `None`
    /// outside the band and on a bound exactly. For the paper's arena this is the
    /// passing side: route 0 = left (x > 0), route 1 = right (x < 0).
    #[inline]
    pub fn band_route(&self, x: f64, y: f64) -> Option<usize> {
        if (self.band.0..=self.band.1).contains(&y) {
            let mut route = 0;
            for &b in self.route_bounds.iter().rev() {
                if x > b {
                    return Some(route);
                }
                if x == b {
                    return None;
                }
                route += 1;
            }
            Some(route)
        } else {
            None
        }
    }

    /// Whether the robot centre `(x, y)` is in the goal box.
    #[inline]
    pub fn in_goal(&self, x: f64, y: f64) -> bool {
        self.goal.contains(x, y)
    }

    /// x of the middle of route `route`'s free lane in the band: between the walls or
    /// dividers (of [`DIVIDER_WIDTH`], centred on the route bounds) that close it. For the
    /// paper's arena, the middle between the obstacle and the wall is not meant (its
    /// bounds are not dividers); use it for the lanes arenas.
    pub fn route_centre(&self, route: usize) -> f64 {
        let k = self.routes();
        let half = DIVIDER_WIDTH / 2.0;
        let east = if route == 0 {
            self.interior.x_max
        } else {
            self.route_bounds[k - 1 - route] - half
        };
        let west = if route + 1 == k {
            self.interior.x_min
        } else {
            self.route_bounds[k - 2 - route] + half
        };
        (east + west) / 2.0
    }
}

/// Most routes an arena may have.
pub const MAX_ROUTES: usize = 6;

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
        let left = Some(Side::Left.route());
        let right = Some(Side::Right.route());
        assert_eq!(a.band_route(35.0, 0.0), left);
        assert_eq!(a.band_route(-35.0, 9.9), right);
        assert_eq!(a.band_route(-35.0, -10.0), right);
        assert_eq!(a.band_route(35.0, 10.1), None);
        assert_eq!(a.band_route(35.0, -10.1), None);
        assert_eq!(a.band_route(0.0, 0.0), None);
        assert_eq!(Side::from_route(1), Some(Side::Right));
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
            obstacles: vec![Rect::new(1.0, -1.0, 0.0, 1.0)],
            ..Arena::default()
        };
        assert!(bad.validate().is_err());
    }
}
