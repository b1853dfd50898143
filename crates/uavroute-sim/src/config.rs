//! The one config tree: every tunable value of a run, loaded from YAML with
//! `deny_unknown_fields`, overridden by `--set key=value`, validated, and written
//! into every run folder so a run can be rebuilt from its folder alone.
//!
//! Defaults are the `Default` impls below; `configs/default.yaml` holds the best
//! known settings and `configs/paper.yaml` the paper's values (SPEC §6).

use serde::{Deserialize, Serialize};
use std::path::Path;

mod mission;
pub use mission::{
    RouteConfig, RoutePotential, ZonePotential, ZonesConfig, MAX_WAYPOINTS, MAX_ZONES,
};

/// A config problem the user can fix: names the file or key and the allowed values.
/// The binary maps it to exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

fn bad(msg: impl Into<String>) -> ConfigError {
    ConfigError(msg.into())
}

/// `seeds`: a list in text (`1-10`), or one seed written as a number.
fn seed_list<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<String>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum List {
        One(u64),
        Text(String),
    }
    Ok(Option::<List>::deserialize(d)?.map(|l| match l {
        List::One(k) => k.to_string(),
        List::Text(t) => t,
    }))
}

/// The most seeds one list may name: a batch of more would not fit in memory anyway
/// (each seed holds its own replay memory), and a typo must not allocate billions.
pub const MAX_SEEDS: usize = 4096;

/// The seeds of a list: `lo-hi` ranges and single seeds separated by commas
/// (`1-4`, `1,3,7-9`), each seed once; the error says what is wrong with `text`.
pub fn parse_seed_list(text: &str) -> Result<Vec<u64>, String> {
    let bad =
        || format!("'{text}' must be seeds or ranges separated by commas, e.g. 1-10 or 1,3,5");
    let mut out = vec![];
    for part in text.split(',') {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if a > b {
            return Err(bad());
        }
        if b - a >= MAX_SEEDS as u64 || out.len() + ((b - a) as usize) >= MAX_SEEDS {
            return Err(format!("'{text}' names more than {MAX_SEEDS} seeds"));
        }
        out.extend(a..=b);
    }
    let mut sorted = out.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != out.len() {
        return Err(format!("'{text}' names a seed twice"));
    }
    Ok(out)
}

/// Whole run configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Run seed: every environment stream, the replay sampler, ε-greedy and the
    /// network initialisation derive from it.
    pub seed: u64,
    /// Train these seeds as one batch (`uavroute train --seeds`, which takes the place
    /// of this key): `1-10`, `1,3,7-9` or one seed; `null`, the default, trains `seed`
    /// alone. Each seed's own run folder gets this config with `seed` set to it and
    /// `seeds` null.
    #[serde(deserialize_with = "seed_list")]
    pub seeds: Option<String>,
    pub env: EnvConfig,
    pub maneuvers: ManeuverConfig,
    pub reward: RewardConfig,
    pub observation: ObservationConfig,
    /// Scenarios beyond the paper (SPEC §10): approach heading and wind, both off by
    /// default, combinable.
    pub scenario: ScenarioConfig,
    pub agent: AgentConfig,
    /// The safety filter between a policy's scores and the maneuver flown
    /// (`crate::filter`): training's acting and targets, evaluation, export.
    pub filter: FilterConfig,
    pub replay: ReplayConfig,
    pub training: TrainingConfig,
    pub logging: LoggingConfig,
    pub eval: EvalConfig,
}

/// Flight area, episode limits and integration (SPEC §1, §3, §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Environments stepped in lockstep (1 = the paper's sequential loop).
    pub num_envs: usize,
    /// Side of the square flight area centred on the target, m.
    pub area_size: f64,
    /// Success radius D_min, m.
    pub d_min: f64,
    /// Decisions per episode before a time-out.
    pub max_steps: u32,
    /// Decision period Ts, s.
    pub dt: f64,
    /// RK4 substeps per decision.
    pub substeps: u32,
    /// `auto`: closed-form arcs for level maneuvers, RK4 otherwise; `rk4`: always RK4.
    pub integrator: Integrator,
    /// Initial (and, for level maneuvers, constant) speed v0, m/s.
    pub v0: f64,
    /// Gravity, m/s².
    pub g: f64,
    /// Share of training episodes (env streams) that start near the target, between
    /// D_min and [`NEAR_START_RADIUS_M`]: close starts are rare under uniform starts (3 %
    /// within 5 km of a 50 km area) but are where the approach scenario's tight turns
    /// into the heading window are learned. Evaluation and held-out episodes always
    /// start uniformly. 0 = uniform training starts (the paper).
    pub near_start_fraction: f64,
    /// Share of training episodes that start in the band along the walls, within
    /// [`EDGE_START_WIDTH_M`] of the area's edge: the episodes where the turn towards the
    /// target leaves the area and the other turn wins are ~0.4 % of uniform starts, too
    /// rare for the critic to learn the walls from. 0 = uniform training starts.
    pub edge_start_fraction: f64,
}

/// How the flight model is advanced over one decision period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    Auto,
    Rk4,
}

/// The maneuver library (SPEC §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ManeuverConfig {
    /// Maximum normal load Ny_max of the hard turns, g.
    pub ny_max: f64,
    /// Explicit library; `null` = the corrected Table I built from `ny_max`.
    pub list: Option<Vec<ManeuverSpec>>,
}

/// One named maneuver as constant controls (Nx, Ny, γ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManeuverSpec {
    pub name: String,
    /// Tangential load Nx, g.
    pub nx: f64,
    /// Normal load Ny, g.
    pub ny: f64,
    /// Bank angle γ, degrees; > 0 turns right.
    pub gamma_deg: f64,
}

/// Keys that fix what a learned policy's inputs and outputs mean: the encoding and its
/// scales (the area for D_max and positions, v0 for the wind), which raw fields exist
/// (the scenarios' switches) and the maneuver each output is. An override of one keeps
/// the network's input width but feeds it numbers of another meaning, so it is refused.
pub const POLICY_MEANING_KEYS: &[&str] = &[
    "observation",
    "env.area_size",
    "env.v0",
    "env.dt",
    "maneuvers",
    "scenario.approach.enabled",
    "scenario.wind.enabled",
    "scenario.wind.observed",
    "scenario.roll.enabled",
    "scenario.roll.observed",
    "scenario.route.enabled",
    "scenario.route.waypoints",
    "scenario.route.lookahead",
    "scenario.zones.enabled",
    "scenario.zones.observed",
    "scenario.zones.clearance_m",
];

/// Tolerance on `Ny·cos γ = 1` and `Nx = 0` for a maneuver to count as level. Config
/// files hold angles with a few decimals (γ = 70.528779° for Ny = 3 leaves
/// `Ny·cos γ − 1 ≈ 2·10⁻⁸`); over an episode of 1000 s such an error climbs by
/// `g·10⁻⁶·t²/2 ≈ 5 m`, far below anything the task measures, so the exact level arc
/// stands for it.
pub const LEVEL_TOL: f64 = 1e-6;

/// The largest library the wall lookahead holds (it is `Copy`, as the observer is).
pub const MAX_MANEUVERS: usize = 16;

impl ManeuverSpec {
    /// Whether the maneuver holds θ = 0 and v constant (its flight is an exact arc).
    pub fn is_level(&self) -> bool {
        self.nx.abs() < LEVEL_TOL
            && (self.ny * self.gamma_deg.to_radians().cos() - 1.0).abs() < LEVEL_TOL
    }
}

/// Reward (paper eq. 8–9, SPEC §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    pub shaping: Shaping,
    /// Reward of the step that reaches D_min.
    pub success: f64,
    /// Reward of the step that leaves the area. A time-out keeps the shaping reward of
    /// its last step (it is a time limit, not a failure state; SPEC §3).
    pub failure: f64,
    /// v_max of eq. 8, m/s: normalises the per-step distance change.
    pub v_max: f64,
    /// Cost of every non-terminal decision, subtracted from the shaping reward: the
    /// task is minimum time, and without it a step of delay costs only (1 − γ)·V, an
    /// action gap too small for the critic to resolve (docs/stability.md). 0 = the paper.
    pub step_cost: f64,
    /// What the shaping measures progress in: the distance to the target (eq. 8), or,
    /// with the approach scenario, the length of the shortest Dubins path to the
    /// approach line (a time-to-go that sees the required heading).
    pub potential: Potential,
}

/// The quantity whose decrease eq. 8 rewards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Potential {
    /// Distance to the target, D_T.
    Distance,
    /// Shortest Dubins path (hard-turn radius) to the approach-line aim point on ψ_f.
    Dubins,
}

/// Per-step shaping of eq. 8.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shaping {
    /// `((D_k − D_k+1)/(v_max·Ts) + 1)/2` in [0, 1], as in the paper.
    Paper,
    /// `(D_k − D_k+1)/(v_max·Ts)` in [−1, 1]: telescopes, no delay incentive.
    Centered,
}

/// Observation encoding (paper eq. 4–5, SPEC §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    pub encoding: Encoding,
    /// With the `area` encoding, adds `sign(Δx)·exp(−(L/2 − |Δx|)/wall_clearance_m)`
    /// and the same for Δz, m (`null`: neither). A decision flies 200 m, which moves
    /// `Δx/(L/2)` by 0.008: too little for the critic to tell the decision that leaves
    /// the area from the one that turns away in time; these read the nearest wall on
    /// each axis, and its side, directly.
    pub wall_clearance_m: Option<f64>,
    /// With the `area` encoding and a level library, adds per maneuver how far inside
    /// the walls the UAV's better hard-turn circle lies after one decision of it, over
    /// this scale in m and clipped to [−1, 1] (`null`: none). ≥ 0 means the UAV could
    /// still circle inside the area, and so is never lost to a wall (`sim::walls`):
    /// what the critic must otherwise infer from the position, which the walls'
    /// nearness shows only on each axis, and what `filter.walls: instant` reads in training.
    pub maneuver_margins_m: Option<f64>,
}

/// How the raw observation becomes the critic's inputs (`sim::observation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Encoding {
    /// `[D_T/D_max, ψ_T/2π, ψ/2π]` (Table III).
    Paper,
    /// `[D_T/D_max, sin Δψ, cos Δψ]`.
    Relative,
    /// `relative` plus the position `[Δx/(L/2), Δz/(L/2)]`: the walls are visible.
    Area,
}

/// Scenarios beyond the paper's task (SPEC §10). Each adds its observation fields,
/// raw export fields, baselines and reference; with both off the task is the paper's,
/// bit for bit (no extra random draws).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    pub approach: ApproachConfig,
    pub wind: WindConfig,
    pub roll: RollConfig,
    pub route: RouteConfig,
    pub zones: ZonesConfig,
}

/// Roll dynamics (SPEC §12.1): the bank follows each maneuver's bank through a pure
/// delay, a first-order lag and a roll-rate limit instead of jumping at the decision.
/// Each range `[lo, hi]` is drawn uniformly per episode (domain randomisation; `lo =
/// hi` fixes the value). Needs a library of level coordinated turns (the default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RollConfig {
    pub enabled: bool,
    /// Time constant τ of the lag, s (0: rate limit only).
    pub tau_s: [f64; 2],
    /// Roll-rate limit p_max, deg/s.
    pub max_rate_deg_s: [f64; 2],
    /// Delay between the decision and the new bank command taking effect, s, < env.dt.
    pub delay_s: [f64; 2],
    /// The critic sees the bank and the roll rate (`false`: hidden; the raw fields
    /// still carry them).
    pub observed: bool,
}

impl Default for RollConfig {
    /// The fit to the JSBSim F-16 under the project's autopilot (docs/jsbsim.md).
    fn default() -> Self {
        RollConfig {
            enabled: false,
            tau_s: [0.12, 0.12],
            max_rate_deg_s: [97.0, 97.0],
            delay_s: [0.27, 0.27],
            observed: true,
        }
    }
}

/// Approach heading (SPEC §10.1): success needs `D_T ≤ D_min` and the heading within
/// `tolerance_deg` of the required arrival heading ψ_f.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApproachConfig {
    pub enabled: bool,
    /// Fixed ψ_f, degrees in the heading convention (from North, positive West);
    /// `null` = uniform in [0°, 360°) per episode.
    pub heading_deg: Option<f64>,
    /// Half-width of the accepted heading window, degrees, in (0, 180).
    pub tolerance_deg: f64,
}

/// Constant horizontal wind (SPEC §10.2): the ground position moves by the air
/// velocity plus the wind; the air-relative flight model is unchanged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    pub enabled: bool,
    /// Per-episode speed uniform in [0, max_speed), m/s; must stay below env.v0 or the
    /// UAV could not make way against it. Default 50 = 0.25·v0.
    pub max_speed: f64,
    /// Fixed speed instead of the draw, m/s.
    pub speed: Option<f64>,
    /// Fixed direction the wind blows towards, degrees in the heading convention;
    /// `null` = uniform per episode.
    pub direction_deg: Option<f64>,
    /// The critic sees the wind (`false`: robustness to unobserved wind; the raw
    /// fields still carry it for the baselines).
    pub observed: bool,
}

impl Default for ApproachConfig {
    fn default() -> Self {
        ApproachConfig {
            enabled: false,
            heading_deg: None,
            tolerance_deg: 30.0,
        }
    }
}

impl Default for WindConfig {
    fn default() -> Self {
        WindConfig {
            enabled: false,
            max_speed: 50.0,
            speed: None,
            direction_deg: None,
            observed: true,
        }
    }
}

/// Critic, learner and exploration (SPEC §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Hidden layer widths (Table IV: 20, 40, 40, 40).
    pub hidden: Vec<usize>,
    /// Discount γ.
    pub gamma: f64,
    /// Adam learning rate η (at the first gradient step).
    pub lr: f64,
    /// Learning rate reached after `lr_decay_steps` gradient steps, linearly from `lr`
    /// (then held): late updates move the final network less.
    pub lr_end: f64,
    /// Gradient steps of the linear decay (0 = constant `lr`). The decay should end
    /// inside the run: the final network is only as steady as its last updates are small
    /// (docs/stability.md).
    pub lr_decay_steps: usize,
    /// Minibatch k.
    pub batch_size: usize,
    /// One gradient step every K environment steps (summed over the batch).
    pub train_every: usize,
    /// Environment steps before the first gradient step.
    pub warmup_steps: usize,
    /// Hard target copy every C gradient steps (used when `tau` is absent).
    pub target_update_every: usize,
    /// Soft target update θ⁻ ← τθ + (1−τ)θ⁻ after each gradient step (`null`: hard copies).
    pub tau: Option<f64>,
    pub loss: Loss,
    /// Clip the gradient's global norm to this value (`null`: no clipping).
    pub grad_clip: Option<f64>,
    /// n of the n-step return in the TD target (1 = the paper's one-step target).
    pub n_step: usize,
    /// Dueling head `Q = V + A − mean(A)` (Wang et al. 2016) instead of plain Q outputs.
    pub dueling: bool,
    /// Bootstrap the TD target through time-outs (they are not true terminals).
    pub time_limit_bootstrap: bool,
    /// ε-greedy: linear from `eps_start` to `eps_end` over `eps_decay_steps` env steps.
    pub eps_start: f64,
    pub eps_end: f64,
    pub eps_decay_steps: usize,
    /// `cpu` or `cuda`. Trainer-only: read by the libtorch crate; inert in this crate
    /// and in the Python module (kept here so one config tree holds every key).
    pub device: String,
    /// torch intra-op threads (set deliberately: tiny ops are slower on many threads).
    /// Trainer-only, inert here like `device`.
    pub threads: usize,
}

/// The safety filter's parameters (`crate::filter`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterConfig {
    /// The wall test: `none`, `instant` (the hard-turn circle after each maneuver,
    /// instant bank; training's acting and Double-DQN targets obey it too) or
    /// `rolling` (the same flown with the roll-in by the slowest configured aircraft,
    /// plus pursuit's choice where pursuit wins from it; a decision-time filter).
    pub walls: WallTest,
    /// Added to the score of pursuit's choice where it is allowed (`rolling`; ≥ 0).
    pub pursuit_prior: f64,
    /// An override of pursuit's allowed choice stands only where pursuit flown on from
    /// it by the centre aircraft of the roll ranges does not capture (`rolling`).
    pub keep_winning_pursuit: bool,
}

/// The safety filter's wall test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallTest {
    None,
    Instant,
    Rolling,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            walls: WallTest::None,
            pursuit_prior: 0.0,
            keep_winning_pursuit: false,
        }
    }
}

/// TD loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Importance-weighted squared TD error (paper eq. 21).
    Mse,
    /// Importance-weighted Huber (δ = 1).
    Huber,
}

/// Replay memory (SPEC §6, paper eq. 12–16, Table V).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayConfig {
    pub kind: ReplayKind,
    /// Transitions kept; the oldest are overwritten.
    pub capacity: usize,
    /// Prioritisation exponent α.
    pub alpha: f64,
    /// Initial IS exponent β0.
    pub beta0: f64,
    /// β increment per sampled batch.
    pub beta_inc: f64,
    /// ε of eq. 13: p = |δ| + ε keeps every transition sampleable.
    pub priority_eps: f64,
    /// Episodes of a baseline stored before training and never overwritten.
    pub demonstrations: DemonstrationsConfig,
}

/// The demonstrator that is not a baseline: of its starts, those pursuit loses and the
/// lag-aware reference's search wins, each flown by the search's winning sequence
/// (roll dynamics on a single target; `crate::evaluate::roll_reference`).
pub const ROLLING_WITNESS: &str = "rolling_witness";

/// Demonstrations (learning from demonstrations, as DQfD does, with its large-margin
/// loss on their rows): before the first training step a baseline flies `episodes` training-like
/// episodes (their own start stream), and every transition goes into the replay
/// memory through the same n-step queue as the agent's. Those rows are kept for the
/// whole run, outside the ring the agent's transitions overwrite, so the critic keeps
/// learning the values along a strong planner's paths (a detour round a zone, a turn
/// prepared before a capture) that ε-greedy exploration rarely flies. Off (`policy:
/// null`) by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DemonstrationsConfig {
    /// A baseline that applies to the task (`uavroute eval --baselines` lists them),
    /// [`ROLLING_WITNESS`], or `null` for none.
    pub policy: Option<String>,
    /// Episodes it flies.
    pub episodes: usize,
    /// Rescues: of this many more training-like starts, those pursuit (of the
    /// current waypoint, on a route) loses and the demonstrator wins are flown by it
    /// and stored too. Uniform starts rarely show what a greedy rule gets wrong (on a
    /// route, 5 in 1000 leave the area, mostly where pursuit turns towards a waypoint
    /// behind a wall that is too close), and stored pursuit-like episodes drown those
    /// few; the screened ones carry exactly that. 0 (the default): none.
    pub rescues: usize,
    /// λ of DQfD's large-margin loss on the demonstration rows of each batch,
    /// `λ·(max_a [Q(s, a) + l·(a ≠ a_E)] − Q(s, a_E))` (Hester et al. 2018, eq. 2):
    /// without it the TD targets alone never make the demonstrated action the greedy
    /// one, since the actions not taken have no data. 0 learns them by TD only.
    pub margin_weight: f64,
    /// The margin `l`, in return units (the step cost is 0.8).
    pub margin: f64,
}

impl Default for DemonstrationsConfig {
    fn default() -> Self {
        DemonstrationsConfig {
            policy: None,
            episodes: 200,
            rescues: 0,
            margin_weight: 1.0,
            margin: 0.8,
        }
    }
}

/// Sampling rule of the memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReplayKind {
    /// PER-DDQN.
    Prioritized,
    /// UER-DDQN (paper Fig. 8 baseline).
    Uniform,
}

/// Training budget, checkpoints and evaluation during training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// Stop after this many finished episodes (paper: 3000).
    pub episodes: usize,
    /// Also stop after this many environment steps (`null` = no limit).
    pub max_env_steps: Option<u64>,
    /// Write `checkpoint.pt` every N finished episodes (and always at the end).
    pub checkpoint_every: usize,
    /// Greedy evaluation on the held-out set every N episodes (0 = never).
    pub heldout_every: usize,
    /// Episodes in the held-out set.
    pub heldout_episodes: usize,
    /// Seed of the held-out set (kept apart from training and the final eval).
    pub heldout_seed: u64,
    /// Which held-out evaluation `best.pt` keeps.
    pub best_by: BestBy,
}

/// How `best.pt` is chosen among the held-out evaluations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BestBy {
    /// The first network with the highest held-out success.
    Success,
    /// The highest held-out success; among equal ones the fewest mean decisions per
    /// episode: once several networks reach the ceiling of winnable episodes, the
    /// fastest of them.
    SuccessThenSteps,
}

/// Output folders and logging cadence (SPEC §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoggingConfig {
    /// Parent folder of run folders.
    pub runs_dir: String,
    /// Learner scalars are averaged over this many gradient steps.
    pub learner_every: usize,
    /// Episodes between `episodes` lines of `train --progress-json`.
    pub progress_every: usize,
    /// Window of the rolling success rate (paper: the last 100 episodes).
    pub rolling_window: usize,
    /// Also keep the network of every held-out evaluation as
    /// `snapshots/ep<episode>.pt` (policy checkpoints), to study learning over time.
    pub heldout_snapshots: bool,
}

/// Final evaluation protocol (SPEC §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    pub episodes: usize,
    /// Evaluation seed; no training stream is derived from the same domain.
    pub seed: u64,
    /// Environments evaluated in lockstep.
    pub num_envs: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 1,
            seeds: None,
            env: EnvConfig::default(),
            maneuvers: ManeuverConfig::default(),
            reward: RewardConfig::default(),
            observation: ObservationConfig::default(),
            scenario: ScenarioConfig::default(),
            agent: AgentConfig::default(),
            filter: FilterConfig::default(),
            replay: ReplayConfig::default(),
            training: TrainingConfig::default(),
            logging: LoggingConfig::default(),
            eval: EvalConfig::default(),
        }
    }
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            num_envs: 16,
            area_size: 50_000.0,
            d_min: 1000.0,
            max_steps: 1000,
            dt: 1.0,
            substeps: 10,
            integrator: Integrator::Auto,
            v0: 200.0,
            g: 9.81,
            near_start_fraction: 0.0,
            edge_start_fraction: 0.0,
        }
    }
}

impl Default for ManeuverConfig {
    fn default() -> Self {
        ManeuverConfig {
            ny_max: 3.0,
            list: None,
        }
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            shaping: Shaping::Centered,
            success: 1.0,
            failure: 0.0,
            v_max: 200.0,
            step_cost: 0.8,
            potential: Potential::Distance,
        }
    }
}

impl Default for ObservationConfig {
    fn default() -> Self {
        ObservationConfig {
            encoding: Encoding::Relative,
            wall_clearance_m: None,
            maneuver_margins_m: None,
        }
    }
}

impl Default for AgentConfig {
    fn default() -> Self {
        AgentConfig {
            hidden: vec![64, 64],
            gamma: 0.99,
            lr: 1e-3,
            lr_end: 1e-4,
            lr_decay_steps: 60_000,
            batch_size: 64,
            train_every: 4,
            warmup_steps: 2000,
            target_update_every: 500,
            tau: None,
            loss: Loss::Mse,
            grad_clip: Some(10.0),
            n_step: 1,
            dueling: false,
            time_limit_bootstrap: true,
            eps_start: 1.0,
            eps_end: 0.02,
            eps_decay_steps: 50_000,
            device: "cpu".into(),
            threads: 1,
        }
    }
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig {
            kind: ReplayKind::Prioritized,
            capacity: 10_000,
            alpha: 0.6,
            beta0: 0.4,
            beta_inc: 1e-4,
            priority_eps: 1e-3,
            demonstrations: DemonstrationsConfig::default(),
        }
    }
}

impl Default for TrainingConfig {
    fn default() -> Self {
        TrainingConfig {
            episodes: 3000,
            max_env_steps: None,
            checkpoint_every: 500,
            heldout_every: 250,
            heldout_episodes: 500,
            heldout_seed: 777,
            best_by: BestBy::Success,
        }
    }
}

impl Default for LoggingConfig {
    fn default() -> Self {
        LoggingConfig {
            runs_dir: "runs".into(),
            learner_every: 100,
            progress_every: 100,
            rolling_window: 100,
            heldout_snapshots: false,
        }
    }
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            episodes: 5000,
            seed: 20_240_607,
            num_envs: 1000,
        }
    }
}

impl Config {
    /// Reads `path`, applies `overrides` (`key.path=value`, value parsed as YAML),
    /// and validates the result.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            bad(format!(
                "cannot read config file '{}': {e} (give an existing YAML file, e.g. configs/default.yaml)",
                path.display()
            ))
        })?;
        Self::from_yaml(&text, overrides).map_err(|e| bad(format!("{}: {}", path.display(), e.0)))
    }

    /// Parses YAML text (empty = all defaults), applies overrides, validates.
    pub fn from_yaml(text: &str, overrides: &[String]) -> Result<Config, ConfigError> {
        let mut doc: serde_yaml::Value =
            serde_yaml::from_str(text).map_err(|e| bad(format!("not valid YAML: {e}")))?;
        if doc.is_null() {
            doc = serde_yaml::Value::Mapping(Default::default());
        }
        rename_legacy_keys(&mut doc)?;
        migrate_wall_shield(&mut doc)?;
        drop_removed_keys(&mut doc)?;
        for o in overrides {
            apply_override(&mut doc, o)?;
        }
        // Again for old names given as overrides (a file's were mapped before them,
        // so that an override of the new name wins over a file's old one).
        migrate_wall_shield(&mut doc)?;
        drop_removed_keys(&mut doc)?;
        let cfg: Config = serde_path_to_error::deserialize(doc).map_err(|e| {
            bad(format!(
                "key '{}': {} (see configs/default.yaml for every key with its default)",
                e.path(),
                e.inner()
            ))
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The config as YAML, as written into run folders.
    /// The value at a dotted key (`"replay.alpha"`, or a whole section: `"env"`) of
    /// the config's YAML tree; `Null` for a key that does not exist.
    pub fn value_at(&self, key: &str) -> serde_yaml::Value {
        let mut v = serde_yaml::to_value(self).expect("config serialises");
        for part in key.split('.') {
            v = v.get(part).cloned().unwrap_or(serde_yaml::Value::Null);
        }
        v
    }

    /// The first of `keys` whose value differs between `self` and `other`, with both
    /// values as one-line YAML.
    pub fn first_difference(
        &self,
        other: &Config,
        keys: &[&str],
    ) -> Option<(String, String, String)> {
        let show = |v: &serde_yaml::Value| {
            serde_yaml::to_string(v)
                .unwrap_or_default()
                .trim()
                .replace('\n', " ")
        };
        keys.iter().find_map(|&k| {
            let (a, b) = (self.value_at(k), other.value_at(k));
            (a != b).then(|| (k.to_string(), show(&a), show(&b)))
        })
    }

    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).expect("config serialises")
    }

    /// The demonstrations' counts and margin (the demonstrator's name is checked where
    /// they are flown, against the baseline registry: the config knows no policies).
    fn validate_demonstrations(&self) -> Result<(), ConfigError> {
        let d = &self.replay.demonstrations;
        let Some(name) = &d.policy else {
            if d.rescues > 0 {
                return Err(bad(format!(
                    "replay.demonstrations.rescues = {} needs a demonstrator: set replay.demonstrations.policy (or rescues=0)",
                    d.rescues
                )));
            }
            return Ok(());
        };
        positive("replay.demonstrations.episodes", d.episodes as f64)?;
        if d.rescues > 0 && name == ROLLING_WITNESS {
            return Err(bad(format!(
                "replay.demonstrations.rescues = {} with {ROLLING_WITNESS}, whose episodes are rescues already; set rescues=0",
                d.rescues
            )));
        }
        non_negative("replay.demonstrations.margin_weight", d.margin_weight)?;
        positive("replay.demonstrations.margin", d.margin)
    }

    /// `observation.wall_clearance_m`: a positive scale, with the `area` encoding.
    fn validate_wall_clearance(&self) -> Result<(), ConfigError> {
        match self.observation.wall_clearance_m {
            Some(c) if !(c.is_finite() && c > 0.0) => Err(bad(format!(
                "observation.wall_clearance_m = {c} must be a positive length in m (or null)"
            ))),
            Some(_) if self.observation.encoding != Encoding::Area => Err(bad(
                "observation.wall_clearance_m needs observation.encoding = area (the walls are only seen there)",
            )),
            _ => Ok(()),
        }
    }

    /// `observation.maneuver_margins_m`: a positive scale, with the `area` encoding and
    /// a library of at most `MAX_MANEUVERS` level maneuvers (whose flight is an arc).
    fn validate_maneuver_margins(&self) -> Result<(), ConfigError> {
        let Some(scale) = self.observation.maneuver_margins_m else {
            return Ok(());
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(bad(format!(
                "observation.maneuver_margins_m = {scale} must be a positive length in m (or null)"
            )));
        }
        if self.observation.encoding != Encoding::Area {
            return Err(bad(
                "observation.maneuver_margins_m needs observation.encoding = area (the walls are only seen there)",
            ));
        }
        // The default table is five level maneuvers.
        let list = self.maneuvers.list.as_deref().unwrap_or_default();
        if list.len() > MAX_MANEUVERS || list.iter().any(|m| !m.is_level()) {
            return Err(bad(format!(
                "observation.maneuver_margins_m needs a library of at most {MAX_MANEUVERS} level maneuvers (maneuvers.list): their flight is an arc"
            )));
        }
        Ok(())
    }

    /// Ranges, finiteness and consistency of every value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let e = &self.env;
        positive("env.num_envs", e.num_envs as f64)?;
        positive("env.area_size", e.area_size)?;
        positive("env.d_min", e.d_min)?;
        if e.d_min * 2.0 >= e.area_size {
            return Err(bad(format!(
                "env.d_min = {} must be less than half of env.area_size = {} (the success disk must fit in the area)",
                e.d_min, e.area_size
            )));
        }
        positive("env.max_steps", e.max_steps as f64)?;
        positive("env.dt", e.dt)?;
        positive("env.substeps", e.substeps as f64)?;
        positive("env.v0", e.v0)?;
        positive("env.g", e.g)?;
        unit_interval("env.near_start_fraction", e.near_start_fraction)?;
        // The radius only matters when some starts are near (small test areas have
        // no near starts).
        if e.near_start_fraction > 0.0
            && !(NEAR_START_RADIUS_M > e.d_min && NEAR_START_RADIUS_M <= e.area_size / 2.0)
        {
            return Err(bad(format!(
                "env.near_start_fraction > 0 starts within {NEAR_START_RADIUS_M} m of the target, which must lie in (env.d_min, env.area_size / 2] = ({}, {}]: set env.near_start_fraction = 0 or enlarge the area",
                e.d_min,
                e.area_size / 2.0
            )));
        }
        unit_interval("env.edge_start_fraction", e.edge_start_fraction)?;
        self.validate_wall_clearance()?;
        if e.near_start_fraction + e.edge_start_fraction > 1.0 {
            return Err(bad(format!(
                "env.near_start_fraction + env.edge_start_fraction = {} + {} must be at most 1 (they are shares of the training starts)",
                e.near_start_fraction, e.edge_start_fraction
            )));
        }
        // Like the radius, the width only matters when some starts are on the edge.
        if e.edge_start_fraction > 0.0 && EDGE_START_WIDTH_M >= e.area_size / 2.0 - e.d_min {
            return Err(bad(format!(
                "env.edge_start_fraction > 0 starts within {EDGE_START_WIDTH_M} m of the edge, which must be less than env.area_size / 2 - env.d_min = {}: set env.edge_start_fraction = 0 or enlarge the area",
                e.area_size / 2.0 - e.d_min
            )));
        }
        let m = &self.maneuvers;
        if !(m.ny_max.is_finite() && m.ny_max > 1.0) {
            return Err(bad(format!(
                "maneuvers.ny_max = {} must be a finite number > 1 (a level turn needs Ny > 1 g)",
                m.ny_max
            )));
        }
        if let Some(list) = &m.list {
            if list.is_empty() {
                return Err(bad(
                    "maneuvers.list is empty: give at least one maneuver, or remove the key for the default table",
                ));
            }
            for (i, s) in list.iter().enumerate() {
                for (k, v) in [("nx", s.nx), ("ny", s.ny), ("gamma_deg", s.gamma_deg)] {
                    finite(&format!("maneuvers.list[{i}].{k}"), v)?;
                }
            }
            // Level flight turns at ψ̇ = −Ny·g·sin γ / v (eq. 3 at θ = 0): a library
            // without any turn can reach no target that is not straight ahead.
            if list
                .iter()
                .all(|s| (s.ny * s.gamma_deg.to_radians().sin()).abs() < 1e-9)
            {
                return Err(bad(
                    "maneuvers.list has no maneuver that turns (every Ny·sin γ is 0): add a turn, e.g. {name: right, nx: 0, ny: 3, gamma_deg: 70.53}",
                ));
            }
        }
        let r = &self.reward;
        finite("reward.success", r.success)?;
        finite("reward.failure", r.failure)?;
        positive("reward.v_max", r.v_max)?;
        if !(r.step_cost.is_finite() && (0.0..1.0).contains(&r.step_cost)) {
            return Err(bad(format!(
                "reward.step_cost = {} must be in [0, 1): flying straight at the target earns at most 1 per step",
                r.step_cost
            )));
        }
        if r.potential == Potential::Dubins && !self.scenario.approach.enabled {
            return Err(bad(
                "reward.potential = dubins measures the path to the approach line: it needs scenario.approach.enabled = true (or use distance)",
            ));
        }
        self.validate_scenario()?;
        self.validate_maneuver_margins()?;
        self.validate_agent()?;
        let p = &self.replay;
        positive("replay.capacity", p.capacity as f64)?;
        unit_interval("replay.alpha", p.alpha)?;
        unit_interval("replay.beta0", p.beta0)?;
        unit_interval("replay.beta_inc", p.beta_inc)?;
        positive("replay.priority_eps", p.priority_eps)?;
        if p.capacity < self.agent.batch_size {
            return Err(bad(format!(
                "replay.capacity = {} is smaller than agent.batch_size = {}",
                p.capacity, self.agent.batch_size
            )));
        }
        self.validate_demonstrations()?;
        if let Some(list) = &self.seeds {
            parse_seed_list(list)
                .map_err(|e| bad(format!("seeds: {e} (or null to train `seed` alone)")))?;
        }
        let t = &self.training;
        positive("training.episodes", t.episodes as f64)?;
        positive("training.checkpoint_every", t.checkpoint_every as f64)?;
        if t.heldout_every > 0 {
            positive("training.heldout_episodes", t.heldout_episodes as f64)?;
        }
        positive("logging.learner_every", self.logging.learner_every as f64)?;
        positive("logging.progress_every", self.logging.progress_every as f64)?;
        positive("logging.rolling_window", self.logging.rolling_window as f64)?;
        if self.logging.runs_dir.is_empty() {
            return Err(bad(
                "logging.runs_dir is empty: give a folder such as 'runs'",
            ));
        }
        positive("eval.episodes", self.eval.episodes as f64)?;
        positive("eval.num_envs", self.eval.num_envs as f64)?;
        Ok(())
    }

    fn validate_scenario(&self) -> Result<(), ConfigError> {
        let a = &self.scenario.approach;
        if let Some(h) = a.heading_deg {
            finite("scenario.approach.heading_deg", h)?;
        }
        if !(a.tolerance_deg > 0.0 && a.tolerance_deg < 180.0) {
            return Err(bad(format!(
                "scenario.approach.tolerance_deg = {} must be in (0, 180) degrees (180 would accept any heading)",
                a.tolerance_deg
            )));
        }
        let w = &self.scenario.wind;
        let v0 = self.env.v0;
        let below_v0 = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 && v < v0 {
                Ok(())
            } else {
                Err(bad(format!(
                    "{key} = {v} must be in [0, env.v0 = {v0}) m/s: against a wind of v0 or more the UAV cannot make way"
                )))
            }
        };
        below_v0("scenario.wind.max_speed", w.max_speed)?;
        if let Some(s) = w.speed {
            below_v0("scenario.wind.speed", s)?;
        }
        if let Some(d) = w.direction_deg {
            finite("scenario.wind.direction_deg", d)?;
        }
        self.validate_roll()?;
        self.validate_missions()
    }

    fn validate_roll(&self) -> Result<(), ConfigError> {
        let r = &self.scenario.roll;
        if !r.enabled {
            return Ok(());
        }
        let range = |key: &str, [lo, hi]: [f64; 2], ok: &dyn Fn(f64) -> bool, what: &str| {
            if lo.is_finite() && hi.is_finite() && lo <= hi && ok(lo) && ok(hi) {
                Ok(())
            } else {
                Err(bad(format!(
                    "scenario.roll.{key} = [{lo}, {hi}] must be a range [lo, hi] with lo <= hi, {what}"
                )))
            }
        };
        range("tau_s", r.tau_s, &|v| v >= 0.0, "in seconds, >= 0")?;
        range(
            "max_rate_deg_s",
            r.max_rate_deg_s,
            &|v| v > 0.0,
            "in deg/s, > 0",
        )?;
        let dt = self.env.dt;
        range(
            "delay_s",
            r.delay_s,
            &|v| (0.0..dt).contains(&v),
            &format!("in seconds, in [0, env.dt = {dt})"),
        )?;
        let coordinated = self
            .maneuvers
            .list
            .as_ref()
            .is_none_or(|lib| lib.iter().all(ManeuverSpec::is_level));
        if !coordinated {
            return Err(bad(
                "scenario.roll needs a library of level coordinated turns (nx = 0, ny·cos γ = 1, as the default library): the bank model turns a maneuver into a bank command",
            ));
        }
        Ok(())
    }

    fn validate_agent(&self) -> Result<(), ConfigError> {
        let a = &self.agent;
        for (i, &h) in a.hidden.iter().enumerate() {
            positive(&format!("agent.hidden[{i}]"), h as f64)?;
        }
        unit_interval("agent.gamma", a.gamma)?;
        positive("agent.lr", a.lr)?;
        positive("agent.lr_end", a.lr_end)?;
        positive("agent.batch_size", a.batch_size as f64)?;
        positive("agent.train_every", a.train_every as f64)?;
        positive("agent.target_update_every", a.target_update_every as f64)?;
        if !(1..=100).contains(&a.n_step) {
            return Err(bad(format!(
                "agent.n_step = {} must be in 1..=100 (1 = one-step targets)",
                a.n_step
            )));
        }
        if let Some(tau) = a.tau {
            if !(tau > 0.0 && tau <= 1.0) {
                return Err(bad(format!("agent.tau = {tau} must be in (0, 1]")));
            }
        }
        if let Some(c) = a.grad_clip {
            positive("agent.grad_clip", c)?;
        }
        unit_interval("agent.eps_start", a.eps_start)?;
        unit_interval("agent.eps_end", a.eps_end)?;
        if a.device != "cpu" && a.device != "cuda" {
            return Err(bad(format!(
                "agent.device = '{}' is not one of: cpu, cuda",
                a.device
            )));
        }
        positive("agent.threads", a.threads as f64)?;
        self.validate_filter()
    }

    /// `filter`: what each wall test needs from the config (what it needs from the
    /// task is checked where the filter is built, `crate::filter::SafetyFilter::of`).
    fn validate_filter(&self) -> Result<(), ConfigError> {
        let f = &self.filter;
        if !(f.pursuit_prior >= 0.0 && f.pursuit_prior.is_finite()) {
            return Err(bad(format!(
                "filter.pursuit_prior = {} must be a finite number >= 0",
                f.pursuit_prior
            )));
        }
        if f.walls != WallTest::Rolling && (f.pursuit_prior != 0.0 || f.keep_winning_pursuit) {
            return Err(bad(
                "filter.pursuit_prior and filter.keep_winning_pursuit need filter.walls: rolling (pursuit's choice and its continuation are the rolling filter's)",
            ));
        }
        match f.walls {
            WallTest::Instant if self.observation.maneuver_margins_m.is_none() => Err(bad(
                "filter.walls: instant trains on the maneuvers' wall margins: set observation.maneuver_margins_m (e.g. 1000)",
            )),
            WallTest::Instant if self.scenario.wind.enabled || self.scenario.roll.enabled => Err(bad(
                "filter.walls: instant's circles assume calm air and an instant bank: set scenario.wind.enabled=false and scenario.roll.enabled=false, or use filter.walls: rolling with roll dynamics",
            )),
            WallTest::Rolling if !self.scenario.roll.enabled => Err(bad(
                "filter.walls: rolling flies the roll-in: set scenario.roll.enabled=true, or use filter.walls: instant",
            )),
            _ => Ok(()),
        }
    }
}

fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(bad(format!("{key} = {v} must be a finite number")))
    }
}

fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(format!("{key} = {v} must be a finite number > 0")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(format!("{key} = {v} must be a finite number >= 0")))
    }
}

fn unit_interval(key: &str, v: f64) -> Result<(), ConfigError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(bad(format!("{key} = {v} must be in [0, 1]")))
    }
}

/// Keys renamed since earlier versions, `(section, old, new)`: run folders and configs
/// written before the rename still load, and a `--set` of the new name overrides them.
const RENAMED: &[(&str, &str, &str)] = &[
    ("training", "eval_every", "heldout_every"),
    ("training", "eval_episodes", "heldout_episodes"),
    ("training", "eval_seed", "heldout_seed"),
];

/// Outer radius of the near starts (`env.near_start_fraction`), m: the approach
/// scenario's tight turns into the heading window happen within 5 km.
pub const NEAR_START_RADIUS_M: f64 = 5000.0;
/// Width of the wall band of the edge starts (`env.edge_start_fraction`), m: a hard
/// turn's diameter (2.9 km) fits in it, so the turn towards the target can leave.
pub const EDGE_START_WIDTH_M: f64 = 3000.0;
/// Longest integration substep while the bank moves, s (error O(h⁵) per substep; the
/// settled part of a decision is an exact arc): the F-16's roll-in lasts ≈ 0.5 s.
pub const ROLL_STEP_S: f64 = 0.25;

/// Keys removed from the tree, `(section, key, the value every config wrote, why)`:
/// a file (or a checkpoint's config) that gives that value still loads, another is
/// refused with the reason.
const REMOVED: &[(&str, &str, f64, &str)] = &[
    (
        "reward",
        "potential_based",
        0.0,
        "with the terminal reward in place of the last step's shaping it was not potential-based, and a potential-based form keeps the base reward's optimum, which with success +1 and failure 0 is to crash into the nearest wall; it collapsed on 5 of 10 seeds (docs/stability.md)",
    ),
    (
        "env",
        "near_start_radius",
        NEAR_START_RADIUS_M,
        "no shipped run set another radius; the near starts lie within 5000 m",
    ),
    (
        "env",
        "edge_start_width",
        EDGE_START_WIDTH_M,
        "no shipped run set another width; the edge starts lie within 3000 m of the edge",
    ),
    (
        "scenario.roll",
        "step_s",
        ROLL_STEP_S,
        "no shipped run set another substep; the bank is integrated in steps of at most 0.25 s",
    ),
];

/// Drops the [`REMOVED`] keys that hold the value every config wrote (`false` counts
/// as 0); refuses any other value with the reason.
fn drop_removed_keys(doc: &mut serde_yaml::Value) -> Result<(), ConfigError> {
    for &(section, key, value, why) in REMOVED {
        let mut node = Some(&mut *doc);
        for part in section.split('.') {
            node = node.and_then(|n| n.get_mut(part));
        }
        let Some(old) = node
            .and_then(|s| s.as_mapping_mut())
            .and_then(|m| m.remove(key))
        else {
            continue;
        };
        let same = match &old {
            serde_yaml::Value::Bool(b) => f64::from(u8::from(*b)) == value,
            v => v.as_f64() == Some(value),
        };
        if !same {
            return Err(bad(format!(
                "{section}.{key} was removed: {why}. Drop the key"
            )));
        }
    }
    Ok(())
}

/// `agent.wall_shield: true` (checkpoints and sidecars before the safety filter) is
/// `filter.walls: instant`; `false` is the default.
fn migrate_wall_shield(doc: &mut serde_yaml::Value) -> Result<(), ConfigError> {
    let Some(old) = doc
        .get_mut("agent")
        .and_then(|s| s.as_mapping_mut())
        .and_then(|m| m.remove("wall_shield"))
    else {
        return Ok(());
    };
    let on = old
        .as_bool()
        .ok_or_else(|| bad("agent.wall_shield (now filter.walls) must be true or false"))?;
    if !on {
        return Ok(());
    }
    let map = doc
        .as_mapping_mut()
        .expect("a mapping: it has an agent section");
    let filter = map
        .entry("filter".into())
        .or_insert_with(|| serde_yaml::Value::Mapping(Default::default()));
    let f = filter
        .as_mapping_mut()
        .ok_or_else(|| bad("filter must be a section"))?;
    if f.get("walls")
        .is_some_and(|w| w.as_str() != Some("instant"))
    {
        return Err(bad(
            "agent.wall_shield: true is the old name of filter.walls: instant, and filter.walls says otherwise: drop agent.wall_shield",
        ));
    }
    f.insert("walls".into(), "instant".into());
    Ok(())
}

/// Rewrites renamed keys of a YAML document to their current names.
fn rename_legacy_keys(doc: &mut serde_yaml::Value) -> Result<(), ConfigError> {
    for &(section, old, new) in RENAMED {
        let Some(map) = doc.get_mut(section).and_then(|s| s.as_mapping_mut()) else {
            continue;
        };
        let Some(v) = map.remove(old) else { continue };
        if map.contains_key(new) {
            return Err(bad(format!(
                "{section}.{old} is the old name of {section}.{new}, and both are given: keep {section}.{new}"
            )));
        }
        map.insert(serde_yaml::Value::String(new.into()), v);
    }
    Ok(())
}

/// Applies one `a.b.c=value` override to the YAML document; the value is parsed as YAML
/// so `0.7`, `true`, `[32, 32]` and `~` work; the deserialiser then checks key and type.
fn apply_override(doc: &mut serde_yaml::Value, o: &str) -> Result<(), ConfigError> {
    let (key, value) = o.split_once('=').ok_or_else(|| {
        bad(format!(
            "override '{o}' is not key=value (e.g. --set replay.alpha=0.7)"
        ))
    })?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(bad(format!(
            "override '{o}' has an empty key part (e.g. --set env.num_envs=16)"
        )));
    }
    let value: serde_yaml::Value = serde_yaml::from_str(value)
        .map_err(|e| bad(format!("override '{o}': value is not valid YAML: {e}")))?;
    let mut node = doc;
    for part in key.split('.') {
        let map = node.as_mapping_mut().ok_or_else(|| {
            bad(format!(
                "override '{o}': '{part}' is inside a value that is not a section"
            ))
        })?;
        let k = serde_yaml::Value::String(part.to_string());
        if !map.contains_key(&k) {
            map.insert(k.clone(), serde_yaml::Value::Mapping(Default::default()));
        }
        node = map.get_mut(&k).expect("just inserted");
    }
    *node = value;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str, overrides: &[&str]) -> String {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        Config::from_yaml(text, &o).unwrap_err().0
    }

    /// The defaults with `overrides`, which must be accepted.
    fn accepted(overrides: &[&str]) -> Config {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        Config::from_yaml("", &o).unwrap()
    }

    #[test]
    fn empty_document_is_all_defaults() {
        assert_eq!(Config::from_yaml("", &[]).unwrap(), Config::default());
    }

    #[test]
    fn yaml_round_trip_is_identity() {
        let c = Config::default();
        assert_eq!(Config::from_yaml(&c.to_yaml(), &[]).unwrap(), c);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = err("replay:\n  alpah: 0.5\n", &[]);
        assert!(e.contains("alpah"), "{e}");
        assert!(e.contains("alpha"), "lists the allowed keys: {e}");
    }

    #[test]
    fn wrong_type_is_named() {
        let e = err("env:\n  num_envs: many\n", &[]);
        assert!(e.contains("key 'env.num_envs'"), "{e}");
    }

    #[test]
    fn out_of_range_values_are_named() {
        assert!(err("replay:\n  alpha: 1.5\n", &[]).contains("replay.alpha"));
        assert!(err("maneuvers:\n  ny_max: 1.0\n", &[]).contains("maneuvers.ny_max"));
        assert!(err("env:\n  d_min: 30000\n", &[]).contains("env.d_min"));
        assert!(err("agent:\n  lr: .nan\n", &[]).contains("agent.lr"));
        assert!(err("env:\n  v0: .inf\n", &[]).contains("env.v0"));
        assert!(err("maneuvers:\n  list: []\n", &[]).contains("maneuvers.list"));
        assert!(err("agent:\n  device: tpu\n", &[]).contains("cpu, cuda"));
    }

    #[test]
    fn bad_scenario_values_are_named() {
        for (o, key) in [
            (
                "scenario.approach.tolerance_deg=0",
                "scenario.approach.tolerance_deg",
            ),
            (
                "scenario.approach.tolerance_deg=-5",
                "scenario.approach.tolerance_deg",
            ),
            (
                "scenario.approach.tolerance_deg=180",
                "scenario.approach.tolerance_deg",
            ),
            (
                "scenario.approach.tolerance_deg=.nan",
                "scenario.approach.tolerance_deg",
            ),
            (
                "scenario.approach.heading_deg=.nan",
                "scenario.approach.heading_deg",
            ),
            ("scenario.wind.max_speed=200", "scenario.wind.max_speed"),
            ("scenario.wind.max_speed=250", "scenario.wind.max_speed"),
            ("scenario.wind.max_speed=-1", "scenario.wind.max_speed"),
            ("scenario.wind.max_speed=.nan", "scenario.wind.max_speed"),
            ("scenario.wind.speed=.inf", "scenario.wind.speed"),
            (
                "scenario.wind.direction_deg=.nan",
                "scenario.wind.direction_deg",
            ),
        ] {
            let e = err("", &[o]);
            assert!(e.contains(key), "{o}: {e}");
        }
        assert!(err("", &["scenario.wind.speed_max=3"]).contains("speed_max"));
        // The near starts' 5 km radius must fit in the area's half-side.
        Config::from_yaml(
            "",
            &[
                "env.near_start_fraction=0.3".into(),
                "env.area_size=10000".into(),
            ],
        )
        .unwrap();
        let e = err("", &["env.near_start_fraction=0.3", "env.area_size=9000"]);
        assert!(e.contains("env.near_start_fraction"), "{e}");
        assert!(err("", &["env.near_start_fraction=1.5"]).contains("env.near_start_fraction"));
        assert!(err("", &["env.edge_start_fraction=-0.1"]).contains("env.edge_start_fraction"));
        assert!(err(
            "",
            &["env.edge_start_fraction=0.6", "env.near_start_fraction=0.5"]
        )
        .contains("must be at most 1"));
        let edge = ["env.edge_start_fraction=0.3", "env.area_size=8000"];
        assert!(err("", &edge).contains("env.edge_start_fraction"));
        let small = [
            "env.area_size=5000".to_string(),
            "env.d_min=400".to_string(),
        ];
        Config::from_yaml("", &small).expect("no near starts: the radius is not checked");
        let ok = [
            "scenario.approach.tolerance_deg=179.9",
            "scenario.wind.max_speed=199.9",
        ];
        let ok: Vec<String> = ok.iter().map(|s| s.to_string()).collect();
        Config::from_yaml("", &ok).unwrap();
    }

    #[test]
    fn a_demonstrator_needs_episodes() {
        let e = err(
            "",
            &[
                "replay.demonstrations.policy=pursuit",
                "replay.demonstrations.episodes=0",
            ],
        );
        assert!(e.contains("replay.demonstrations.episodes"), "{e}");
        let e = err(
            "",
            &[
                "replay.demonstrations.policy=pursuit",
                "replay.demonstrations.margin_weight=-1",
            ],
        );
        assert!(e.contains("replay.demonstrations.margin_weight"), "{e}");
        let e = err(
            "",
            &[
                "replay.demonstrations.policy=pursuit",
                "replay.demonstrations.margin=0",
            ],
        );
        assert!(e.contains("replay.demonstrations.margin "), "{e}");
        assert!(err("", &["replay.demonstrations.pilot=pursuit"]).contains("pilot"));
        let c = accepted(&["replay.demonstrations.policy=tangent_graph"]);
        assert_eq!(
            c.replay.demonstrations.policy.as_deref(),
            Some("tangent_graph")
        );
    }

    #[test]
    fn bad_mission_values_are_named() {
        let route = "scenario.route.enabled=true";
        let zones = "scenario.zones.enabled=true";
        // A Dubins potential with the approach scenario on, which it needs.
        let dubins = ["scenario.approach.enabled=true", "reward.potential=dubins"];
        for (o, key) in [
            (
                vec![route, "scenario.route.waypoints=1"],
                "scenario.route.waypoints",
            ),
            (
                vec![route, "scenario.route.waypoints=9"],
                "scenario.route.waypoints",
            ),
            (
                vec![route, "scenario.route.turn_deg=[0, 190]"],
                "scenario.route.turn_deg",
            ),
            (
                vec![route, "scenario.route.capture_m=2500"],
                "scenario.route.capture_m",
            ),
            (
                vec![route, "scenario.route.lookahead=3"],
                "scenario.route.lookahead",
            ),
            (
                vec![route, "env.near_start_fraction=0.3"],
                "env.near_start_fraction",
            ),
            ([&[route][..], &dubins].concat(), "scenario.route shapes"),
            (
                vec![zones, "scenario.zones.count=0"],
                "scenario.zones.count",
            ),
            (
                vec![zones, "scenario.zones.observed=9"],
                "scenario.zones.observed",
            ),
            (
                vec![zones, "scenario.zones.radius_m=[2000, 9000]"],
                "scenario.zones.radius_m",
            ),
            (
                vec![zones, "scenario.zones.clearance_m=0"],
                "scenario.zones.clearance_m",
            ),
            (
                vec![zones, "scenario.zones.clearance_m=.nan"],
                "scenario.zones.clearance_m",
            ),
            (
                [&[zones, "scenario.zones.potential=around"][..], &dubins].concat(),
                "scenario.zones.potential = around",
            ),
            (
                [&[zones, "scenario.zones.potential=planner"][..], &dubins].concat(),
                "scenario.zones.potential = planner",
            ),
            (
                vec![
                    zones,
                    "scenario.zones.potential=planner",
                    "scenario.route.enabled=true",
                    "scenario.route.potential=route",
                ],
                "scenario.route.potential = leg",
            ),
        ] {
            let e = err("", &o);
            assert!(e.contains(key), "{o:?}: {e}");
        }
        accepted(&[zones, "scenario.zones.potential=around"]);
        accepted(&[zones, "scenario.zones.potential=planner"]);
        accepted(&[
            zones,
            "scenario.zones.potential=planner",
            "scenario.route.enabled=true",
        ]);
        accepted(&[&[zones][..], &dubins].concat());
    }

    #[test]
    fn maneuver_margins_need_a_scale_the_area_encoding_and_a_level_library() {
        let area = "observation.encoding=area";
        for bad in ["0", "-5", ".nan"] {
            let e = err(
                "",
                &[area, &format!("observation.maneuver_margins_m={bad}")],
            );
            assert!(e.contains("observation.maneuver_margins_m"), "{bad}: {e}");
        }
        let e = err("", &["observation.maneuver_margins_m=1000"]);
        assert!(e.contains("observation.encoding = area"), "{e}");
        let climb = "maneuvers:\n  list:\n    - {name: climb, nx: 0.5, ny: 1.0, gamma_deg: 0.0}\n    - {name: right, nx: 0, ny: 3, gamma_deg: 70.53}\n";
        let e = err(climb, &[area, "observation.maneuver_margins_m=1000"]);
        assert!(e.contains("level maneuvers"), "{e}");
        accepted(&[area, "observation.maneuver_margins_m=1000"]);
    }

    #[test]
    fn the_instant_filter_needs_the_margins_calm_air_and_an_instant_bank() {
        let (area, margins) = (
            "observation.encoding=area",
            "observation.maneuver_margins_m=1000",
        );
        let e = err("", &[area, "filter.walls=instant"]);
        assert!(e.contains("observation.maneuver_margins_m"), "{e}");
        for scenario in ["scenario.wind.enabled=true", "scenario.roll.enabled=true"] {
            let e = err("", &[area, margins, "filter.walls=instant", scenario]);
            assert!(e.contains("filter.walls: rolling"), "{scenario}: {e}");
        }
        accepted(&[area, margins, "filter.walls=instant"]);
    }

    #[test]
    fn the_prior_and_the_keep_rule_need_the_rolling_filter() {
        for k in ["filter.pursuit_prior=1", "filter.keep_winning_pursuit=true"] {
            let e = err("", &[k]);
            assert!(e.contains("filter.walls: rolling"), "{k}: {e}");
        }
        let e = err("", &["filter.walls=rolling"]);
        assert!(e.contains("scenario.roll.enabled=true"), "{e}");
        for bad in ["-1", ".nan", ".inf"] {
            let e = err(
                "",
                &[
                    "scenario.roll.enabled=true",
                    "filter.walls=rolling",
                    &format!("filter.pursuit_prior={bad}"),
                ],
            );
            assert!(e.contains("filter.pursuit_prior"), "{bad}: {e}");
        }
        accepted(&[
            "scenario.roll.enabled=true",
            "filter.walls=rolling",
            "filter.pursuit_prior=1",
            "filter.keep_winning_pursuit=true",
        ]);
    }

    /// Configs written before the removal say `reward.potential_based: false`.
    #[test]
    fn the_removed_potential_based_key_reads_when_false_and_is_refused_when_true() {
        assert_eq!(
            Config::from_yaml("reward:\n  potential_based: false\n", &[]).unwrap(),
            Config::default()
        );
        let e = err("reward:\n  potential_based: true\n", &[]);
        assert!(
            e.contains("was removed") && e.contains("Drop the key"),
            "{e}"
        );
    }

    /// Every removed key reads at the value every config wrote, in a file or a
    /// `--set`, and another value is refused naming the key.
    #[test]
    fn removed_keys_read_at_their_one_value_and_refuse_another() {
        for &(section, key, value, _) in REMOVED {
            let parts: Vec<&str> = section.split('.').collect();
            let mut yaml = String::new();
            for (depth, part) in parts.iter().enumerate() {
                yaml += &format!("{}{part}:\n", "  ".repeat(depth));
            }
            yaml += &format!("{}{key}: {value}\n", "  ".repeat(parts.len()));
            assert_eq!(
                Config::from_yaml(&yaml, &[]).unwrap(),
                Config::default(),
                "{yaml}"
            );
            let set = format!("{section}.{key}={value}");
            assert_eq!(
                Config::from_yaml("", std::slice::from_ref(&set)).unwrap(),
                Config::default(),
                "{set}"
            );
            let other = format!("{section}.{key}={}", value + 1.0);
            let e = err("", &[other.as_str()]);
            assert!(e.contains(&format!("{section}.{key} was removed")), "{e}");
        }
    }

    /// Checkpoints and sidecars written before the filter say `agent.wall_shield`.
    #[test]
    fn the_old_wall_shield_key_reads_as_the_instant_filter() {
        let base = "observation:\n  encoding: area\n  maneuver_margins_m: 1000\n";
        let on = Config::from_yaml(&format!("{base}agent:\n  wall_shield: true\n"), &[]).unwrap();
        assert_eq!(on.filter.walls, WallTest::Instant);
        let off = Config::from_yaml(&format!("{base}agent:\n  wall_shield: false\n"), &[]).unwrap();
        assert_eq!(off.filter.walls, WallTest::None);
        let e = Config::from_yaml(
            &format!("{base}agent:\n  wall_shield: true\nfilter:\n  walls: none\n"),
            &[],
        )
        .unwrap_err();
        assert!(e.0.contains("drop agent.wall_shield"), "{e}");
        // Given as an override, too.
        let set = Config::from_yaml(base, &["agent.wall_shield=true".into()]).unwrap();
        assert_eq!(set.filter.walls, WallTest::Instant);
        let e = Config::from_yaml("agent:\n  wall_shield: 3\n", &[]).unwrap_err();
        assert!(e.0.contains("true or false"), "{e}");
    }

    #[test]
    fn wall_clearance_needs_a_positive_scale_and_the_area_encoding() {
        let area = "observation.encoding=area";
        for bad in ["0", "-5", ".nan"] {
            let e = err("", &[area, &format!("observation.wall_clearance_m={bad}")]);
            assert!(e.contains("observation.wall_clearance_m"), "{bad}: {e}");
        }
        let e = err("", &["observation.wall_clearance_m=1000"]);
        assert!(e.contains("observation.encoding = area"), "{e}");
        accepted(&[area, "observation.wall_clearance_m=1000"]);
    }

    #[test]
    fn negative_capacity_is_a_type_error() {
        let e = err("replay:\n  capacity: -5\n", &[]);
        assert!(e.contains("key 'replay.capacity'"), "{e}");
    }

    #[test]
    fn overrides_set_nested_keys_and_are_validated() {
        let o = ["replay.alpha=0.7".to_string(), "env.num_envs=4".to_string()];
        let c = Config::from_yaml("", &o).unwrap();
        assert_eq!(c.replay.alpha, 0.7);
        assert_eq!(c.env.num_envs, 4);
        let c = Config::from_yaml("", &["agent.hidden=[8, 8]".to_string()]).unwrap();
        assert_eq!(c.agent.hidden, vec![8, 8]);
        assert!(err("", &["replay.alpha=2"]).contains("replay.alpha"));
        assert!(err("", &["replay.alhpa=0.2"]).contains("alhpa"));
    }

    #[test]
    fn a_seed_list_is_text_or_one_number_and_bad_lists_are_named() {
        assert_eq!(accepted(&["seeds=1-4"]).seeds.as_deref(), Some("1-4"));
        let one = Config::from_yaml("seeds: 7\n", &[]).unwrap();
        assert_eq!(one.seeds.as_deref(), Some("7"));
        assert_eq!(parse_seed_list("1,3,7-9").unwrap(), [1, 3, 7, 8, 9]);
        for bad in [
            "4-1",
            "1,,2",
            "x",
            "1-2,2",
            "1-10000000000",
            "1-4000,5000-5100",
        ] {
            let e = err(&format!("seeds: '{bad}'\n"), &[]);
            assert!(e.starts_with("seeds: "), "{bad}: {e}");
        }
        assert!(
            Config::from_yaml("seeds: [1, 2]\n", &[]).is_err(),
            "a YAML list is refused"
        );
    }

    #[test]
    fn bad_override_syntax_is_explained() {
        assert!(err("", &["replay.alpha"]).contains("key=value"));
        assert!(err("", &["replay..alpha=1"]).contains("empty key"));
        assert!(err("seed: 3\n", &["seed.x=1"]).contains("not a section"));
        assert!(err("", &["seed.x=1"]).contains("key 'seed'"));
    }

    #[test]
    fn missing_file_is_named() {
        let e = Config::load(Path::new("/nonexistent/x.yaml"), &[])
            .unwrap_err()
            .0;
        assert!(e.contains("/nonexistent/x.yaml"), "{e}");
    }

    #[test]
    fn unreadable_yaml_is_reported() {
        assert!(err("env: [unclosed", &[]).contains("YAML"));
    }

    #[test]
    fn renamed_keys_load_and_the_new_name_overrides_them() {
        let old = "training:\n  eval_every: 250\n  eval_episodes: 300\n";
        let c = Config::from_yaml(old, &[]).unwrap();
        assert_eq!(
            (c.training.heldout_every, c.training.heldout_episodes),
            (250, 300)
        );
        let o = Config::from_yaml(old, &["training.heldout_every=50".to_string()]).unwrap();
        assert_eq!(o.training.heldout_every, 50);
        let both = "training:\n  eval_every: 250\n  heldout_every: 100\n";
        assert!(err(both, &[]).contains("old name of training.heldout_every"));
    }
}
