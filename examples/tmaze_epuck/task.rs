//! The cued T-maze navigation task, and its K-route family, as a [`resq::Environment`].
//!
//! One decision is one motor primitive (11 × 64 ms). The observation is the eight
//! sensor readings scaled to [0, 1] followed by the cue input(s), shown in the
//! observations seen at the forced decisions (the reset observation and those after the
//! first `forced_steps − 1` steps) and 0 afterwards. With K routes the cue is either one
//! input at K levels in [−1.5, 1.5] (route r: `1.5·(1 − 2r/(K − 1))`; for K = 2 the
//! paper's `1.5·c`, c = +1 left, −1 right) or K one-hot inputs at 1.5
//! ([`CueEncoding`]). All randomness — cue, start pose,
//! wheel slip, sensor noise — comes from the generator passed to `reset`/`step`.
//!
//! Choices the spec leaves open, fixed here:
//! - the goal test is made once per decision, on the pose at its end; collisions and the
//!   passing side are checked at every sub-step;
//! - on a collision the robot stops at the first overlapping sub-step pose (the pose the
//!   trajectory shows);
//! - readings come from the true distance to the first surface (the arena is closed, so
//!   there always is one), plus noise, then clipped to [0, range].

use rand::{Rng, RngExt};
use resq::{ActionMask, Environment, Status, Step};

use crate::arena::{Arena, Side};
use crate::epuck::{
    Drive, Kinematic, NUM_SENSORS, Pose, Primitive, RobotConfig, SensorConfig, Sensors,
    WheelSpeeds, invalid,
};

/// The agent's three actions; `index()` is the action number in the [`Environment`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Action {
    /// Action 0: the left primitive (agent encoding −1).
    Left = 0,
    /// Action 1: the forward primitive (agent encoding 0); also the only action allowed
    /// at forced steps, where it runs slow-forward.
    Forward = 1,
    /// Action 2: the right primitive (agent encoding +1).
    Right = 2,
}

impl Action {
    /// All actions, by index.
    pub const ALL: [Action; 3] = [Action::Left, Action::Forward, Action::Right];

    /// The action with environment index `index`, if any.
    pub fn from_index(index: usize) -> Option<Action> {
        Self::ALL.get(index).copied()
    }

    /// The environment index (0, 1, 2).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The motor primitive the action runs at a free (non-forced) decision.
    pub fn primitive(self) -> Primitive {
        match self {
            Action::Left => Primitive::Left,
            Action::Forward => Primitive::Forward,
            Action::Right => Primitive::Right,
        }
    }

    /// The mirror image (left ↔ right).
    pub fn mirrored(self) -> Action {
        match self {
            Action::Left => Action::Right,
            Action::Forward => Action::Forward,
            Action::Right => Action::Left,
        }
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// The robot centre reached the goal box after passing on the cued side.
    Success,
    /// The body hit a wall or the obstacle.
    Collision,
    /// The decision limit was reached (truncation).
    Timeout,
    /// The goal was reached on the wrong side, with
    /// [`TaskConfig::wrong_side_terminal`] set.
    WrongSide,
}

impl Outcome {
    /// `"success"`, `"collision"`, `"timeout"` or `"wrong_side"`, for CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Collision => "collision",
            Outcome::Timeout => "timeout",
            Outcome::WrongSide => "wrong_side",
        }
    }
}

/// What the task records of the robot's path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum TrajectoryRecording {
    /// Nothing.
    Off,
    /// The pose at reset and after every decision.
    #[default]
    Decisions,
    /// The pose at reset and after every sub-step (11 per decision).
    SubSteps,
}

/// Configuration of the task. `Default` is the paper's task.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `robot` | [`RobotConfig::default`] | validated | kinematics, primitives, slip |
/// | `sensors` | [`SensorConfig::default`] | validated | layout, range, noise |
/// | `arena` | [`Arena::default`] | validated | walls, obstacle, start, goal |
/// | `start_heading_deg` | −90 | finite | start heading before jitter, degrees |
/// | `start_heading_jitter_deg` | 1.2 | ≥ 0 | heading += U(0, jitter), degrees |
/// | `forced_steps` | 3 | < `max_decisions` | slow-forward decisions showing the cue |
/// | `cue_amplitude` | 1.5 | finite | cue input = amplitude · c during forced steps |
/// | `cue_encoding` | `Levels` | — | one input at K levels, or K one-hot inputs |
/// | `max_decisions` | 60 | ≥ 1 | decisions (forced included) before truncation |
/// | `step_reward` | −1 | finite | reward of every decision that is not a success |
/// | `goal_reward` | 0 | finite | reward of the successful decision |
/// | `wrong_side_terminal` | false | — | goal on the wrong side ends the episode as a failure |
/// | `cue` | `None` | < routes | force this route's cue in every episode (`None`: uniform; K = 2: c = ±1 w.p. ½) |
/// | `trajectory` | `Decisions` | — | what [`TMaze::trajectory`] records |
#[derive(Debug, Clone, PartialEq)]
pub struct TaskConfig {
    /// Robot kinematics.
    pub robot: RobotConfig,
    /// Distance sensors.
    pub sensors: SensorConfig,
    /// Arena geometry.
    pub arena: Arena,
    /// Start heading, degrees CCW from +x, before jitter.
    pub start_heading_deg: f64,
    /// Upper end of the uniform heading jitter, degrees.
    pub start_heading_jitter_deg: f64,
    /// Number of forced slow-forward decisions at the start, during which the cue shows.
    pub forced_steps: usize,
    /// Magnitude of the cue input.
    pub cue_amplitude: f64,
    /// How the cue is presented to the agent.
    pub cue_encoding: CueEncoding,
    /// Episode length limit in decisions (forced included).
    pub max_decisions: usize,
    /// Reward per decision that does not reach the goal (collisions included).
    pub step_reward: f64,
    /// Reward of the decision that reaches the goal on the cued side.
    pub goal_reward: f64,
    /// Whether reaching the goal on the wrong side ends the episode as a failure.
    pub wrong_side_terminal: bool,
    /// A cue (route index, 0 = left for K = 2) for every episode instead of a random one.
    pub cue: Option<usize>,
    /// Trajectory recording.
    pub trajectory: TrajectoryRecording,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            robot: RobotConfig::default(),
            sensors: SensorConfig::default(),
            arena: Arena::default(),
            start_heading_deg: -90.0,
            start_heading_jitter_deg: 1.2,
            forced_steps: 3,
            cue_amplitude: 1.5,
            cue_encoding: CueEncoding::Levels,
            max_decisions: 60,
            step_reward: -1.0,
            goal_reward: 0.0,
            wrong_side_terminal: false,
            cue: None,
            trajectory: TrajectoryRecording::Decisions,
        }
    }
}

/// How the cue names one of K routes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, clap::ValueEnum)]
pub enum CueEncoding {
    /// One input at K evenly spaced levels in [−amplitude, amplitude] (route 0 at
    /// +amplitude); K = 2 is the paper's ±1.5.
    #[default]
    Levels,
    /// K inputs, the cued route's at +amplitude, the others 0.
    OneHot,
}

impl CueEncoding {
    /// `"levels"` or `"one-hot"`.
    pub fn name(self) -> &'static str {
        match self {
            CueEncoding::Levels => "levels",
            CueEncoding::OneHot => "one-hot",
        }
    }
}

/// Episode limit of the K-route task for `routes` = K, indexed by K: the paper's 60
/// decisions for its 25-decision shortest path, scaled by 60 / 25 to each K's longest
/// shortest path (the breadth-first search of `routes::tests` checks both numbers).
pub const EPISODE_LIMITS: [usize; crate::arena::MAX_ROUTES + 1] = [0, 0, 60, 72, 72, 74, 77];

impl TaskConfig {
    /// The task with `routes` routes ([`Arena::with_routes`]), its episode limit from
    /// [`EPISODE_LIMITS`]; everything else as [`Default`]. `with_routes(2)` is the paper.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] from [`Arena::with_routes`].
    pub fn with_routes(routes: usize) -> resq::Result<Self> {
        Ok(TaskConfig {
            arena: Arena::with_routes(routes)?,
            max_decisions: EPISODE_LIMITS[routes],
            ..TaskConfig::default()
        })
    }

    /// Number of routes K.
    pub fn routes(&self) -> usize {
        self.arena.routes()
    }

    /// Inputs the cue occupies: 1 (levels) or K (one-hot).
    pub fn cue_inputs(&self) -> usize {
        match self.cue_encoding {
            CueEncoding::Levels => 1,
            CueEncoding::OneHot => self.routes(),
        }
    }

    /// Observation length: 8 sensors and the cue input(s).
    pub fn observation_dim(&self) -> usize {
        NUM_SENSORS + self.cue_inputs()
    }

    /// The paper's task with wheel slip and sensor noise switched off.
    pub fn noise_free() -> Self {
        let mut c = TaskConfig::default();
        c.robot.slip = 0.0;
        c.sensors.noise_std = 0.0;
        c
    }

    /// Checks every field against the range in the table above.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> resq::Result<()> {
        self.robot.validate()?;
        self.sensors.validate()?;
        self.arena.validate()?;
        if !self.start_heading_deg.is_finite() {
            return Err(invalid(
                "start_heading_deg",
                self.start_heading_deg,
                "finite",
            ));
        }
        let j = self.start_heading_jitter_deg;
        if !(j.is_finite() && j >= 0.0) {
            return Err(invalid("start_heading_jitter_deg", j, "finite and ≥ 0"));
        }
        if self.max_decisions == 0 {
            return Err(invalid("max_decisions", 0.0, "≥ 1"));
        }
        if let Some(cue) = self.cue
            && cue >= self.routes()
        {
            return Err(invalid(
                "cue",
                cue as f64,
                "a route index below the number of routes",
            ));
        }
        if self.forced_steps >= self.max_decisions {
            return Err(invalid(
                "forced_steps",
                self.forced_steps as f64,
                "< max_decisions",
            ));
        }
        for (name, v) in [
            ("cue_amplitude", self.cue_amplitude),
            ("step_reward", self.step_reward),
            ("goal_reward", self.goal_reward),
        ] {
            if !v.is_finite() {
                return Err(invalid(name, v, "finite"));
            }
        }
        Ok(())
    }
}

/// The simulated world without episode bookkeeping: robot, sensors and arena. Shared by
/// [`TMaze`] and the breadth-first solvability search.
#[derive(Debug, Clone)]
pub struct World {
    robot: RobotConfig,
    drive: Drive,
    sensors: Sensors,
    arena: Arena,
}

impl World {
    /// The world of `config` (assumed validated).
    pub fn new(config: &TaskConfig) -> Self {
        World {
            robot: config.robot.clone(),
            drive: Drive::new(&config.robot),
            sensors: Sensors::new(&config.sensors),
            arena: config.arena.clone(),
        }
    }

    /// The arena.
    pub fn arena(&self) -> &Arena {
        &self.arena
    }

    /// Wheel speeds of `primitive`.
    pub fn speeds(&self, primitive: Primitive) -> WheelSpeeds {
        self.robot.speeds(primitive)
    }

    /// Runs one primitive sub-step by sub-step: slip (if `rng` is given and slip is on),
    /// exact arc, passing-side update, collision test. Stops at the first colliding
    /// sub-step and returns `true`. Appends every sub-step pose to `log` if given.
    /// Leaves `state`'s cosine and sine freshly recomputed.
    #[inline]
    pub fn run_primitive(
        &self,
        state: &mut Kinematic,
        side: &mut Option<usize>,
        speeds: WheelSpeeds,
        mut rng: Option<&mut dyn Rng>,
        mut log: Option<&mut Vec<Pose>>,
    ) -> bool {
        let r = self.robot.body_radius;
        let mut collided = false;
        for _ in 0..self.robot.sub_steps {
            let s = self.drive.slipped(speeds, rng.as_deref_mut());
            self.drive.sub_step(state, s);
            let Pose { x, y, .. } = state.pose;
            if let Some(band) = self.arena.band_route(x, y) {
                *side = Some(band);
            }
            if let Some(log) = log.as_deref_mut() {
                log.push(state.pose);
            }
            if self.arena.collides(x, y, r) {
                collided = true;
                break;
            }
        }
        state.renormalize();
        collided
    }

    /// Sensor readings in cm at `state`: true ray distances, plus noise if `rng` is given
    /// and noise is on, clipped to [0, range].
    #[inline]
    pub fn read_sensors(
        &self,
        state: &Kinematic,
        rng: Option<&mut dyn Rng>,
        out: &mut [f64; NUM_SENSORS],
    ) {
        let arena = &self.arena;
        self.sensors.true_distances(
            state,
            |ox, oy, dx, dy| arena.ray_distance(ox, oy, dx, dy),
            out,
        );
        self.sensors.add_noise(out, rng);
    }

    /// Whether a disc of the robot's radius at `(x, y)` collides.
    pub fn collides(&self, x: f64, y: f64) -> bool {
        self.arena.collides(x, y, self.robot.body_radius)
    }
}

/// Misuse of [`TMaze::step`] (the simulation itself cannot fail).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TaskError {
    /// `step` was called with an action outside [`Environment::allowed_actions`].
    #[error("action {action} is not allowed now (allowed: {allowed:?})")]
    InvalidAction {
        /// The action passed.
        action: usize,
        /// The actions that were allowed.
        allowed: ActionMask,
    },
    /// `step` was called before the first `reset` or after the episode ended.
    #[error("no episode in progress: call reset first")]
    EpisodeOver,
    /// The observation buffer has the wrong length.
    #[error("observation buffer has length {found}, expected {expected}")]
    ObservationLength {
        /// [`Environment::observation_dim`].
        expected: usize,
        /// The length passed.
        found: usize,
    },
}

/// A finished (or running) episode in a few numbers: one `episodes.csv` row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeSummary {
    /// The cue shown (route index; 0 = left for K = 2).
    pub cue: usize,
    /// How it ended (`None` while running).
    pub outcome: Option<Outcome>,
    /// Decisions taken, forced ones included.
    pub length: usize,
    /// The route the robot centre was last on while inside the band (for K = 2 the side
    /// of the obstacle; `None` if it never entered the band).
    pub passing_side: Option<usize>,
}

/// The cued e-puck T-maze, an [`Environment`] with 9 inputs and 3 actions.
///
/// Build it with [`TMaze::new`], then `reset` / `step` with a caller-owned
/// `[f64; OBSERVATION_DIM]` buffer and the agent's generator. After each step the
/// accessors ([`summary`](Self::summary), [`trajectory`](Self::trajectory), …) describe
/// the episode so far; they stay valid after it ends, until the next `reset`.
#[derive(Debug, Clone)]
pub struct TMaze {
    config: TaskConfig,
    world: World,
    state: Kinematic,
    side: Option<usize>,
    cue: usize,
    next_cue: Option<usize>,
    decisions: usize,
    outcome: Option<Outcome>,
    running: bool,
    readings: [f64; NUM_SENSORS],
    trajectory: Vec<Pose>,
}

/// Observation length: 8 sensors and the cue.
pub const OBSERVATION_DIM: usize = NUM_SENSORS + 1;

impl TMaze {
    /// A task from a validated copy of `config`. No episode runs until
    /// [`reset`](Environment::reset).
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] from [`TaskConfig::validate`].
    pub fn new(config: TaskConfig) -> resq::Result<Self> {
        config.validate()?;
        let capacity = match config.trajectory {
            TrajectoryRecording::Off => 0,
            TrajectoryRecording::Decisions => config.max_decisions + 1,
            TrajectoryRecording::SubSteps => config.max_decisions * config.robot.sub_steps + 1,
        };
        let start = Kinematic::new(Pose::default());
        Ok(TMaze {
            world: World::new(&config),
            state: start,
            side: None,
            cue: 0,
            next_cue: None,
            decisions: 0,
            outcome: None,
            running: false,
            readings: [0.0; NUM_SENSORS],
            trajectory: Vec::with_capacity(capacity),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TaskConfig {
        &self.config
    }

    /// The simulated world (for drawing the arena, or for searches).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Forces the cue of the next episode only (`None` clears a pending override). Takes
    /// precedence over [`TaskConfig::cue`]. The random cue is drawn anyway, so forcing it
    /// does not shift the random stream: the same seed gives the same start pose for
    /// either cue.
    pub fn set_next_cue(&mut self, cue: Option<usize>) {
        self.next_cue = cue;
    }

    /// The cue (route index) of the current (or last) episode.
    pub fn cue(&self) -> usize {
        self.cue
    }

    /// The robot pose now.
    pub fn pose(&self) -> Pose {
        self.state.pose
    }

    /// The passing side so far (see [`EpisodeSummary::passing_side`]).
    pub fn passing_side(&self) -> Option<usize> {
        self.side
    }

    /// Decisions taken in this episode, forced ones included.
    pub fn decisions(&self) -> usize {
        self.decisions
    }

    /// How the episode ended, `None` while it runs.
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// Whether an episode is in progress (reset was called and it has not ended).
    pub fn is_running(&self) -> bool {
        self.running
    }

    /// Whether the next decision is forced (only action 1, run as slow-forward).
    pub fn is_forced(&self) -> bool {
        self.decisions < self.config.forced_steps
    }

    /// The last sensor readings in cm (after noise and clipping).
    pub fn readings(&self) -> &[f64; NUM_SENSORS] {
        &self.readings
    }

    /// The recorded path of this episode (see [`TrajectoryRecording`]); empty if
    /// recording is off. Valid until the next `reset`.
    pub fn trajectory(&self) -> &[Pose] {
        &self.trajectory
    }

    /// Cue, outcome, length and passing side of this episode.
    pub fn summary(&self) -> EpisodeSummary {
        EpisodeSummary {
            cue: self.cue,
            outcome: self.outcome,
            length: self.decisions,
            passing_side: self.side,
        }
    }

    /// Moves the robot (tests only: e.g. to replay a search from its exact start pose).
    #[cfg(test)]
    pub(crate) fn set_pose_for_test(&mut self, pose: Pose) {
        self.state = Kinematic::new(pose);
        self.trajectory.clear();
        self.record();
    }

    fn record(&mut self) {
        if self.config.trajectory == TrajectoryRecording::Decisions
            || (self.config.trajectory == TrajectoryRecording::SubSteps && self.decisions == 0)
        {
            self.trajectory.push(self.state.pose);
        }
    }

    fn observe(&mut self, rng: &mut dyn Rng, obs: &mut [f64]) {
        self.world
            .read_sensors(&self.state, Some(rng), &mut self.readings);
        let inv_range = 1.0 / self.config.sensors.range;
        for (o, r) in obs.iter_mut().zip(&self.readings) {
            *o = r * inv_range;
        }
        let cue = &mut obs[NUM_SENSORS..];
        cue.fill(0.0);
        if self.is_forced() {
            let a = self.config.cue_amplitude;
            match self.config.cue_encoding {
                CueEncoding::Levels => {
                    let k = self.config.routes();
                    cue[0] = a * (1.0 - 2.0 * self.cue as f64 / (k - 1) as f64);
                }
                CueEncoding::OneHot => cue[self.cue] = a,
            }
        }
    }

    fn check_obs(&self, obs: &[f64]) -> Result<(), TaskError> {
        let expected = self.config.observation_dim();
        if obs.len() == expected {
            Ok(())
        } else {
            Err(TaskError::ObservationLength {
                expected,
                found: obs.len(),
            })
        }
    }
}

impl Environment for TMaze {
    type Error = TaskError;

    fn observation_dim(&self) -> usize {
        self.config.observation_dim()
    }

    fn num_actions(&self) -> usize {
        Action::ALL.len()
    }

    /// Draws, in this order: the cue (a bit for K = 2, as the paper's task always has;
    /// uniform over K otherwise), start x, start y, heading jitter, then 8 sensor normals
    /// (if noise is on).
    fn reset(&mut self, rng: &mut dyn Rng, obs: &mut [f64]) -> Result<(), TaskError> {
        self.check_obs(obs)?;
        let routes = self.config.routes();
        let random_cue = if routes == 2 {
            if rng.random_bool(0.5) {
                Side::Left.route()
            } else {
                Side::Right.route()
            }
        } else {
            rng.random_range(0..routes)
        };
        self.cue = self
            .next_cue
            .take()
            .or(self.config.cue)
            .unwrap_or(random_cue);
        let s = &self.config.arena.start;
        let x = rng.random_range(s.x_min..=s.x_max);
        let y = rng.random_range(s.y_min..=s.y_max);
        let jitter = self.config.start_heading_jitter_deg;
        let heading = self.config.start_heading_deg
            + if jitter > 0.0 {
                rng.random_range(0.0..jitter)
            } else {
                0.0
            };
        self.state = Kinematic::new(Pose::new(x, y, heading.to_radians()));
        self.side = None;
        self.decisions = 0;
        self.outcome = None;
        self.running = true;
        self.trajectory.clear();
        self.record();
        self.observe(rng, obs);
        Ok(())
    }

    /// Runs the primitive of `action` (slow-forward at forced steps), then reports:
    /// collision → `Terminated { success: false }`, reward −1; goal on the cued side →
    /// `Terminated { success: true }`, reward 0; goal on the wrong side with
    /// `wrong_side_terminal` → `Terminated { success: false }`; the decision limit →
    /// `Truncated`; otherwise `Running`, reward −1.
    fn step(
        &mut self,
        action: usize,
        rng: &mut dyn Rng,
        obs: &mut [f64],
    ) -> Result<Step, TaskError> {
        if !self.running {
            return Err(TaskError::EpisodeOver);
        }
        self.check_obs(obs)?;
        let allowed = self.allowed_actions();
        let chosen = Action::from_index(action).filter(|_| allowed.contains(action));
        let Some(chosen) = chosen else {
            return Err(TaskError::InvalidAction { action, allowed });
        };
        let primitive = if self.is_forced() {
            Primitive::SlowForward
        } else {
            chosen.primitive()
        };
        let speeds = self.world.speeds(primitive);
        let log = (self.config.trajectory == TrajectoryRecording::SubSteps)
            .then_some(&mut self.trajectory);
        let collided = self.world.run_primitive(
            &mut self.state,
            &mut self.side,
            speeds,
            Some(&mut *rng),
            log,
        );
        self.decisions += 1;
        self.record();

        let Pose { x, y, .. } = self.state.pose;
        let in_goal = !collided && self.world.arena.in_goal(x, y);
        let outcome = if collided {
            Some(Outcome::Collision)
        } else if in_goal && self.side == Some(self.cue) {
            Some(Outcome::Success)
        } else if in_goal && self.config.wrong_side_terminal {
            Some(Outcome::WrongSide)
        } else if self.decisions >= self.config.max_decisions {
            Some(Outcome::Timeout)
        } else {
            None
        };
        let (reward, status) = match outcome {
            Some(Outcome::Success) => (
                self.config.goal_reward,
                Status::Terminated { success: true },
            ),
            Some(Outcome::Collision | Outcome::WrongSide) => (
                self.config.step_reward,
                Status::Terminated { success: false },
            ),
            Some(Outcome::Timeout) => (self.config.step_reward, Status::Truncated),
            None => (self.config.step_reward, Status::Running),
        };
        self.outcome = outcome;
        self.running = outcome.is_none();
        self.observe(rng, obs);
        Ok(Step { reward, status })
    }

    fn allowed_actions(&self) -> ActionMask {
        if self.is_forced() {
            ActionMask::only(Action::Forward.index())
        } else {
            ActionMask::all(Action::ALL.len())
        }
    }
}

/// A fixed, open-loop action sequence of 29 decisions (forced ones included, as
/// `Forward`) that reaches the goal on the `cue` side with noise off from anywhere in the
/// start box (checked at its corners, centre and both heading extremes): three turns
/// towards the cued corridor, down it, two turns towards the goal, one back, straight
/// in. The right-cue sequence is the mirror image of the left one.
pub fn scripted_actions(cue: Side) -> Vec<Action> {
    use Action::{Forward as F, Left as L, Right as R};
    let runs: [(Action, usize); 9] = [
        (F, 3),
        (L, 3),
        (F, 4),
        (R, 3),
        (F, 7),
        (R, 2),
        (F, 2),
        (L, 1),
        (F, 4),
    ];
    let left = runs.iter().flat_map(|&(a, n)| std::iter::repeat_n(a, n));
    match cue {
        Side::Left => left.collect(),
        Side::Right => left.map(Action::mirrored).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::epuck::SensorLayout;

    fn run_script(env: &mut TMaze, seed: u64, actions: &[Action]) -> (Status, usize) {
        let mut rng = resq::seeded_rng(seed);
        let mut obs = [0.0; OBSERVATION_DIM];
        env.reset(&mut rng, &mut obs).unwrap();
        let mut status = Status::Running;
        for a in actions {
            status = env.step(a.index(), &mut rng, &mut obs).unwrap().status;
            if status.is_done() {
                break;
            }
        }
        (status, env.decisions())
    }

    #[test]
    fn scripted_controller_reaches_the_goal_on_both_cues() {
        let mut env = TMaze::new(TaskConfig::noise_free()).unwrap();
        for cue in [Side::Left, Side::Right] {
            for seed in 0..50 {
                env.set_next_cue(Some(cue.route()));
                let (status, len) = run_script(&mut env, seed, &scripted_actions(cue));
                assert_eq!(
                    status,
                    Status::Terminated { success: true },
                    "cue {cue:?} seed {seed}: {:?}",
                    env.pose()
                );
                assert!(len <= 30, "{len}");
                assert_eq!(env.passing_side(), Some(cue.route()));
                assert_eq!(env.outcome(), Some(Outcome::Success));
            }
        }
    }

    #[test]
    fn wrong_side_goal_is_nothing_by_default_and_failure_as_an_option() {
        // The left-cue script, run under the right cue, reaches the goal on the wrong side.
        let actions = scripted_actions(Side::Left);
        let mut env = TMaze::new(TaskConfig {
            cue: Some(Side::Right.route()),
            ..TaskConfig::noise_free()
        })
        .unwrap();
        let mut rng = resq::seeded_rng(4);
        let mut obs = [0.0; OBSERVATION_DIM];
        env.reset(&mut rng, &mut obs).unwrap();
        let mut entered_goal = false;
        for a in &actions {
            let step = env.step(a.index(), &mut rng, &mut obs).unwrap();
            let p = env.pose();
            if env.config().arena.in_goal(p.x, p.y) {
                entered_goal = true;
                assert_eq!(
                    step,
                    Step {
                        reward: -1.0,
                        status: Status::Running
                    }
                );
                break;
            }
        }
        assert!(entered_goal);
        assert_eq!(env.passing_side(), Some(Side::Left.route()));

        let cfg = TaskConfig {
            cue: Some(Side::Right.route()),
            wrong_side_terminal: true,
            ..TaskConfig::noise_free()
        };
        let mut env = TMaze::new(cfg).unwrap();
        let (status, _) = run_script(&mut env, 4, &actions);
        assert_eq!(status, Status::Terminated { success: false });
        assert_eq!(env.outcome(), Some(Outcome::WrongSide));
    }

    #[test]
    fn forced_steps_mask_and_cue_input_timing() {
        let mut env = TMaze::new(TaskConfig {
            cue: Some(Side::Right.route()),
            ..TaskConfig::default()
        })
        .unwrap();
        let mut rng = resq::seeded_rng(9);
        let mut obs = [0.0; OBSERVATION_DIM];
        assert_eq!(env.step(1, &mut rng, &mut obs), Err(TaskError::EpisodeOver));
        env.reset(&mut rng, &mut obs).unwrap();
        assert_eq!(env.cue(), Side::Right.route());
        let mut cue_inputs = vec![obs[8]];
        let y0 = env.pose().y;
        for k in 0..3 {
            assert_eq!(env.allowed_actions(), ActionMask::only(1), "decision {k}");
            assert!(matches!(
                env.step(0, &mut rng, &mut obs),
                Err(TaskError::InvalidAction { action: 0, .. })
            ));
            env.step(1, &mut rng, &mut obs).unwrap();
            cue_inputs.push(obs[8]);
        }
        assert_eq!(cue_inputs, [-1.5, -1.5, -1.5, 0.0]);
        // Slow forward: 3 × 2.27 cm south, give or take slip.
        let dy = y0 - env.pose().y;
        assert!((dy - 3.0 * 2.267).abs() < 0.3, "{dy}");
        assert_eq!(env.allowed_actions(), ActionMask::all(3));
        assert!(matches!(
            env.step(3, &mut rng, &mut obs),
            Err(TaskError::InvalidAction { action: 3, .. })
        ));
        let mut short = [0.0; 8];
        assert!(matches!(
            env.step(1, &mut rng, &mut short),
            Err(TaskError::ObservationLength { .. })
        ));
        env.step(0, &mut rng, &mut obs).unwrap();
        assert_eq!(obs[8], 0.0);
        assert!(obs[..8].iter().all(|o| (0.0..=1.0).contains(o)));
    }

    #[test]
    fn truncates_at_60_decisions() {
        // Turning left on the spot-ish forever: circles of radius 7.8 cm in the start area
        // never hit a wall (the obstacle top is at y = 10, the circle stays above y ≈ 22).
        let mut env = TMaze::new(TaskConfig::noise_free()).unwrap();
        let mut rng = resq::seeded_rng(2);
        let mut obs = [0.0; OBSERVATION_DIM];
        env.reset(&mut rng, &mut obs).unwrap();
        let mut last = None;
        for k in 1..=60 {
            let a = if env.is_forced() { 1 } else { 0 };
            let step = env.step(a, &mut rng, &mut obs).unwrap();
            assert_eq!(step.reward, -1.0);
            if k < 60 {
                assert_eq!(step.status, Status::Running, "decision {k}");
            }
            last = Some(step.status);
        }
        assert_eq!(last, Some(Status::Truncated));
        assert_eq!(env.outcome(), Some(Outcome::Timeout));
        assert_eq!(env.decisions(), 60);
        assert_eq!(env.trajectory().len(), 61);
        assert_eq!(env.step(0, &mut rng, &mut obs), Err(TaskError::EpisodeOver));
    }

    #[test]
    fn collision_terminates_with_failure() {
        // Straight ahead from the start box runs into the obstacle's top face.
        let mut env = TMaze::new(TaskConfig::noise_free()).unwrap();
        let mut rng = resq::seeded_rng(5);
        let mut obs = [0.0; OBSERVATION_DIM];
        env.reset(&mut rng, &mut obs).unwrap();
        let mut last = Step {
            reward: 0.0,
            status: Status::Running,
        };
        while !last.status.is_done() {
            last = env.step(1, &mut rng, &mut obs).unwrap();
        }
        assert_eq!(
            last,
            Step {
                reward: -1.0,
                status: Status::Terminated { success: false }
            }
        );
        assert_eq!(env.outcome(), Some(Outcome::Collision));
        let p = env.pose();
        // Stopped at the first overlapping sub-step: less than one sub-step (0.41 cm) in.
        assert!(p.y < 13.5 && p.y > 13.5 - 0.42, "{p:?}");
        assert_eq!(env.summary().passing_side, None);
        // The frontal sensors see the obstacle about 10 − (y − 3.3) cm away.
        assert!(
            env.readings()[0] < 1.0 && env.readings()[7] < 1.0,
            "{:?}",
            env.readings()
        );
    }

    #[test]
    fn same_seed_same_episode() {
        let run = |seed| {
            let mut env = TMaze::new(TaskConfig {
                trajectory: TrajectoryRecording::SubSteps,
                ..TaskConfig::default()
            })
            .unwrap();
            let mut rng = resq::seeded_rng(seed);
            let mut obs = [0.0; OBSERVATION_DIM];
            let mut all = Vec::new();
            for _ in 0..3 {
                env.reset(&mut rng, &mut obs).unwrap();
                all.extend_from_slice(&obs);
                loop {
                    let a = if env.is_forced() {
                        1
                    } else {
                        rng.random_range(0..3)
                    };
                    let step = env.step(a, &mut rng, &mut obs).unwrap();
                    all.extend_from_slice(&obs);
                    if step.status.is_done() {
                        break;
                    }
                }
                all.extend(env.trajectory().iter().flat_map(|p| [p.x, p.y, p.theta]));
            }
            all
        };
        assert_eq!(run(11), run(11));
        assert_ne!(run(11), run(12));
    }

    #[test]
    fn forcing_the_cue_keeps_the_start_pose() {
        let mut env = TMaze::new(TaskConfig::default()).unwrap();
        let mut obs = [0.0; OBSERVATION_DIM];
        let mut starts = Vec::new();
        for cue in [Side::Left, Side::Right] {
            env.set_next_cue(Some(cue.route()));
            env.reset(&mut resq::seeded_rng(3), &mut obs).unwrap();
            assert_eq!(env.cue(), cue.route());
            assert_eq!(obs[8], 1.5 * cue.sign());
            starts.push(env.pose());
        }
        assert_eq!(starts[0], starts[1]);
        let s = env.config().arena.start;
        assert!(s.contains(starts[0].x, starts[0].y));
        let deg = starts[0].theta.to_degrees();
        assert!((-90.0..=-88.8).contains(&deg), "{deg}");
    }

    #[test]
    fn random_cues_are_balanced_and_sub_step_trajectories_have_11_per_decision() {
        let mut env = TMaze::new(TaskConfig {
            trajectory: TrajectoryRecording::SubSteps,
            ..TaskConfig::default()
        })
        .unwrap();
        let mut rng = resq::seeded_rng(0);
        let mut obs = [0.0; OBSERVATION_DIM];
        let mut lefts = 0;
        for _ in 0..400 {
            env.reset(&mut rng, &mut obs).unwrap();
            lefts += usize::from(env.cue() == Side::Left.route());
        }
        assert!((160..240).contains(&lefts), "{lefts}");
        env.step(1, &mut rng, &mut obs).unwrap();
        env.step(1, &mut rng, &mut obs).unwrap();
        assert_eq!(env.trajectory().len(), 1 + 2 * 11);
        // The trajectory buffer is allocated once for the longest episode and reused.
        let buffer = env.trajectory().as_ptr();
        for _ in 0..20 {
            env.reset(&mut rng, &mut obs).unwrap();
            while env
                .step(1, &mut rng, &mut obs)
                .is_ok_and(|s| !s.status.is_done())
            {}
            assert_eq!(env.trajectory().as_ptr(), buffer);
        }
        let off = TMaze::new(TaskConfig {
            trajectory: TrajectoryRecording::Off,
            ..TaskConfig::default()
        });
        let mut off = off.unwrap();
        off.reset(&mut rng, &mut obs).unwrap();
        assert!(off.trajectory().is_empty());
    }

    #[test]
    fn invalid_configs_are_rejected() {
        let bad = TaskConfig {
            forced_steps: 60,
            ..TaskConfig::default()
        };
        assert!(matches!(
            TMaze::new(bad),
            Err(resq::Error::InvalidParameter {
                name: "forced_steps",
                ..
            })
        ));
        let bad = TaskConfig {
            start_heading_jitter_deg: -1.0,
            ..TaskConfig::default()
        };
        assert!(TMaze::new(bad).is_err());
    }

    #[test]
    fn frontal_fan_rays_against_the_obstacle_top() {
        // From (0, 30) facing south, a radially mounted ray at bearing α starts 3.3 cm out
        // and meets the obstacle top (y = 10) after 20 / cos α − 3.3 cm.
        let config = TaskConfig {
            sensors: SensorConfig {
                layout: SensorLayout::FrontalFan,
                ..SensorConfig::default()
            },
            ..TaskConfig::noise_free()
        };
        let world = World::new(&config);
        let state = Kinematic::new(Pose::new(0.0, 30.0, -std::f64::consts::FRAC_PI_2));
        let mut r = [0.0; NUM_SENSORS];
        world.read_sensors(&state, None, &mut r);
        let expect = |deg: f64| 20.0 / deg.to_radians().cos() - 3.3;
        for (i, j, deg) in [(0, 7, 11.25), (1, 6, 33.75)] {
            assert!((r[i] - expect(deg)).abs() < 1e-9, "{i}: {r:?}");
            assert!((r[j] - expect(deg)).abs() < 1e-9, "{j}: {r:?}");
        }
        // ±56.25° would need 32.7 cm, ±78.75° passes beside the obstacle: clipped to 30.
        assert_eq!([r[2], r[3], r[4], r[5]], [30.0; 4]);
    }

    #[test]
    fn sensor_noise_has_the_specified_statistics() {
        // Pose (35, 0) facing south: sensor 5 (+90°, robot's left) looks east at the east
        // wall from x = 35 + 3.3: true distance 11.7 cm, far from both clip bounds.
        let world = World::new(&TaskConfig::default());
        let state = Kinematic::new(Pose::new(35.0, 0.0, -std::f64::consts::FRAC_PI_2));
        let mut clean = [0.0; NUM_SENSORS];
        world.read_sensors(&state, None, &mut clean);
        assert!((clean[5] - 11.7).abs() < 1e-9, "{clean:?}");
        // Sensor 2 (−90°, robot's right) looks west at the obstacle's east face (x = 20):
        // 35 − 3.3 − 20 = 11.7 cm as well.
        assert!((clean[2] - 11.7).abs() < 1e-9, "{clean:?}");
        // Forward (−17.2°/+17.1° from south) sees nothing within 30 cm: clipped.
        assert_eq!(clean[0], 30.0);
        assert_eq!(clean[7], 30.0);
        let mut rng = resq::seeded_rng(8);
        let n = 20_000;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        let mut out = [0.0; NUM_SENSORS];
        for _ in 0..n {
            world.read_sensors(&state, Some(&mut rng), &mut out);
            let e = out[5] - clean[5];
            sum += e;
            sum_sq += e * e;
            assert!(out.iter().all(|r| (0.0..=30.0).contains(r)));
        }
        let mean = sum / n as f64;
        let std = (sum_sq / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 0.1, "mean {mean}");
        assert!((std - 3.0).abs() < 0.1, "std {std}");
    }
}

#[cfg(test)]
mod timing {
    use super::*;

    fn ns_per_decision(config: TaskConfig) -> f64 {
        let mut env = TMaze::new(config).unwrap();
        let mut rng = resq::seeded_rng(0);
        let mut obs = [0.0; OBSERVATION_DIM];
        env.reset(&mut rng, &mut obs).unwrap();
        let n = 500_000;
        let t = std::time::Instant::now();
        for k in 0..n {
            // A cheap deterministic policy, so the timing is the environment's.
            let a = if env.is_forced() { 1 } else { (k * 7 / 5) % 3 };
            if env.step(a, &mut rng, &mut obs).unwrap().status.is_done() {
                env.reset(&mut rng, &mut obs).unwrap();
            }
        }
        t.elapsed().as_secs_f64() * 1e9 / n as f64
    }

    /// `cargo test --example tmaze_epuck -- --ignored --nocapture decision_cost`
    #[test]
    #[ignore = "timing; run by hand"]
    fn decision_cost() {
        for _ in 0..3 {
            let on = ns_per_decision(TaskConfig::default());
            let off = ns_per_decision(TaskConfig::noise_free());
            let untraced = ns_per_decision(TaskConfig {
                trajectory: TrajectoryRecording::Off,
                ..TaskConfig::default()
            });
            eprintln!(
                "ns per decision: noise on {on:.0}, noise off {off:.0}, noise on + no trajectory {untraced:.0}"
            );
        }
    }
}
