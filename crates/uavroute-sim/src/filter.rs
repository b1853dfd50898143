//! The safety filter (`filter.*`; Alshiekh et al. 2018, "Safe reinforcement learning
//! via shielding"): wraps any policy that scores the maneuvers — a learned critic, an
//! ensemble, a baseline — and returns the best-scored maneuver the walls allow.
//! `uavroute eval`, `uavroute simulate`, `shielded_pursuit`, the Python policy loader
//! (and so the Gymnasium and JSBSim evaluations) decide through it; training's instant
//! test masks whole batches from the margins the observer computed with the same
//! geometry (`sim::walls`, tested equal here).
//!
//! Its parameters:
//! - `walls: instant` — a maneuver is allowed when after it the hard-turn circle of
//!   the instant-bank flight model still lies inside the area ([`WallLookahead`]; a
//!   decision reads the margins the observer wrote into the raw row, the numbers
//!   training's mask encodes). In
//!   calm air with an instant bank the circle being flown stays such a circle, so from
//!   a pose where some maneuver is allowed the one taken leaves a pose where one is.
//! - `walls: rolling` — the same test flown with the roll-in ([`RollingWallLookahead`],
//!   SPEC §12) by the slowest aircraft the configured roll ranges allow, and also
//!   pursuit's own choice where pursuit flown on from it captures the target without
//!   leaving the area (the circle test asks for more than a win needs). For the slowest
//!   aircraft some allowed maneuver always leaves a state where one is allowed; a
//!   faster-rolling aircraft ends its roll-in elsewhere, so for it this is no bound.
//! - `pursuit_prior` K (rolling) — K is added to the score of pursuit's choice where it
//!   is allowed: the wrapped policy overrides pursuit only where it scores another
//!   maneuver more than K higher.
//! - `keep_winning_pursuit` (rolling) — an override of pursuit's allowed choice stands
//!   only where pursuit flown on from it by the aircraft at the centre of the ranges
//!   (the nominal one) does not capture the target.
//!
//! Where no maneuver is allowed (a start already heading out) every one is, and the
//! decision is counted as one without a safe action. Every decision is counted by what
//! changed the wrapped policy's choice ([`Interventions`]), so a report can say what
//! decided.

use crate::config::{ConfigError, WallTest};
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::dubins::Pose;
use crate::sim::observation::{bearing, Observations};
use crate::sim::roll::BankedPose;
use crate::sim::rolling_walls::RollingWallLookahead;
use crate::sim::task::Task;
use crate::sim::walls::WallLookahead;
use serde::Serialize;

/// What changed the wrapped policy's choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// The walls forbade it.
    Mask,
    /// The prior on pursuit's choice outweighed it.
    Prior,
    /// The keep rule restored pursuit's winning choice.
    Keep,
}

/// One filtered decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// The maneuver flown.
    pub action: usize,
    /// The wrapped policy's own choice (its best score, the first on a tie).
    pub policy: usize,
    /// Why the two differ (`None` where they agree).
    pub cause: Option<Cause>,
    /// No maneuver passed the wall test, so every one was let through.
    pub no_safe_action: bool,
}

/// Counts of a filter's decisions, for the report's "what decided" rows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Interventions {
    pub decisions: u64,
    pub by_mask: u64,
    pub by_prior: u64,
    pub by_keep: u64,
    pub no_safe_action: u64,
    pub episodes: u64,
    /// Episodes with at least one changed decision.
    pub episodes_changed: u64,
}

impl Interventions {
    /// Decisions where the flown maneuver is not the wrapped policy's.
    pub fn changed(&self) -> u64 {
        self.by_mask + self.by_prior + self.by_keep
    }

    fn count(&mut self, d: &Decision) {
        self.decisions += 1;
        match d.cause {
            Some(Cause::Mask) => self.by_mask += 1,
            Some(Cause::Prior) => self.by_prior += 1,
            Some(Cause::Keep) => self.by_keep += 1,
            None => {}
        }
        self.no_safe_action += u64::from(d.no_safe_action);
    }
}

/// The wall test of the filter.
enum Walls {
    /// The lookahead, and the raw column of the first maneuver margin: a decision reads
    /// the margins the observer wrote (the very numbers training's mask encodes).
    Instant(WallLookahead, usize),
    Rolling {
        /// Flown by the slowest aircraft of the ranges: the margins and the rescue of
        /// pursuit's choice.
        slowest: RollingWallLookahead,
        /// Flown by the aircraft at the centre: the keep rule's continuation.
        centre: RollingWallLookahead,
    },
}

/// The safety filter of one task: its wall test, prior and keep rule, each env's
/// command in flight, and the counts of what it changed.
pub struct SafetyFilter {
    walls: Walls,
    pursuit: PursuitPolicy,
    prior: f64,
    keep: bool,
    /// Raw column of the bank (rolling).
    bank_at: usize,
    d_min: f64,
    /// Decisions a pursuit continuation flies before it counts as lost.
    horizon: u32,
    /// Each env's bank command in flight (rolling): its previous decision's.
    command: Vec<f64>,
    /// Each env's (decided, changed a decision) in its current episode.
    episode: Vec<(bool, bool)>,
    margins: Vec<f64>,
    allowed: Vec<bool>,
    counts: Interventions,
}

impl SafetyFilter {
    /// The filter `task`'s config asks for (`None` for `filter.walls: none`), or why
    /// the task does not admit it.
    pub fn of(task: &Task) -> Result<Option<SafetyFilter>, ConfigError> {
        let f = &task.filter;
        match f.walls {
            WallTest::None => Ok(None),
            walls => {
                SafetyFilter::new(task, walls, f.pursuit_prior, f.keep_winning_pursuit).map(Some)
            }
        }
    }

    /// A filter with the wall test `walls` (not `none`), prior and keep rule on `task`.
    pub fn new(
        task: &Task,
        walls: WallTest,
        prior: f64,
        keep: bool,
    ) -> Result<SafetyFilter, ConfigError> {
        let sc = &task.scenario;
        let walls = match walls {
            WallTest::None => return Err(ConfigError("a filter needs a wall test".into())),
            WallTest::Instant => {
                let w = task.wall_lookahead().filter(|_| {
                    sc.roll.is_none()
                        && sc.wind.is_none()
                        && task.observer.encoding == crate::config::Encoding::Area
                });
                let w = w.filter(|_| task.observer.margins_dim() > 0).ok_or_else(|| {
                    ConfigError(
                        "filter.walls: instant needs the area encoding (observation.encoding: area) with observation.maneuver_margins_m, level maneuvers, calm air and no roll dynamics (its circles assume an instant bank); with roll dynamics use filter.walls: rolling".into(),
                    )
                })?;
                Walls::Instant(w, task.observer.margins_raw_at())
            }
            WallTest::Rolling => {
                let plain = sc.route.is_none() && sc.approach.is_none() && sc.wind.is_none();
                let slowest = RollingWallLookahead::of(task).filter(|_| plain).ok_or_else(|| {
                    ConfigError(
                        "filter.walls: rolling needs roll dynamics (scenario.roll.enabled: true), a single target without an approach heading, calm air and level maneuvers (configs/f16.yaml's task)".into(),
                    )
                })?;
                Walls::Rolling {
                    centre: slowest.at_centre(),
                    slowest,
                }
            }
        };
        if !matches!(walls, Walls::Rolling { .. }) && (prior != 0.0 || keep) {
            return Err(ConfigError(
                "filter.pursuit_prior and filter.keep_winning_pursuit need filter.walls: rolling"
                    .into(),
            ));
        }
        let n = task.maneuvers.len();
        Ok(SafetyFilter {
            walls,
            pursuit: PursuitPolicy::new(task),
            prior,
            keep,
            bank_at: task.observer.bank_at(),
            d_min: task.d_min,
            horizon: task.max_steps,
            command: Vec::new(),
            episode: Vec::new(),
            margins: vec![0.0; n],
            allowed: vec![false; n],
            counts: Interventions::default(),
        })
    }

    /// The filter's name for reports: its wall test and parameters.
    pub fn describe(&self) -> String {
        match self.walls {
            Walls::Instant(..) => "instant walls".into(),
            Walls::Rolling { .. } => format!(
                "rolling walls, pursuit prior {}{}",
                self.prior,
                if self.keep { ", keep rule" } else { "" }
            ),
        }
    }

    /// What the filter changed so far (an episode counts once it has a decision).
    pub fn interventions(&self) -> Interventions {
        let mut c = self.counts;
        for &e in &self.episode {
            count_episode(&mut c, e);
        }
        c
    }

    /// Env `env` starts an episode: wings level (trimmed), nothing changed yet.
    pub fn begin_episode(&mut self, env: usize) {
        self.grow(env);
        self.command[env] = 0.0;
        count_episode(&mut self.counts, std::mem::take(&mut self.episode[env]));
    }

    fn grow(&mut self, env: usize) {
        if self.command.len() <= env {
            self.command.resize(env + 1, 0.0);
            self.episode.resize(env + 1, (false, false));
        }
    }

    /// The decision for env `env` at raw row `raw`, given the wrapped policy's score of
    /// each maneuver. `command` is the bank in flight where the caller knows it (the
    /// JSBSim env); `None` uses the bank of this filter's previous decision for `env`
    /// (what the simulation flies).
    pub fn choose(
        &mut self,
        env: usize,
        raw: &[f32],
        scores: &[f64],
        command: Option<f64>,
    ) -> Decision {
        self.grow(env);
        if let Some(c) = command {
            self.command[env] = c;
        }
        let d = self.decide(raw, scores, self.command[env]);
        if let Walls::Rolling { slowest, .. } = &self.walls {
            self.command[env] = slowest.banks()[d.action];
        }
        self.counts.count(&d);
        let e = &mut self.episode[env];
        *e = (true, e.1 || d.cause.is_some());
        d
    }

    /// [`Self::choose`] without state: the decision at `raw` with `command` in flight.
    pub fn decide(&mut self, raw: &[f32], scores: &[f64], command: f64) -> Decision {
        assert_eq!(scores.len(), self.allowed.len(), "one score per maneuver");
        let (pose, dpsi) = self.pose_of(raw);
        let no_safe_action = !self.judge(pose, command, dpsi, Some(raw));
        let policy = best(scores, |_| true);
        let masked = best(scores, |a| self.allowed[a]);
        let own = self.pursuit.action_for(dpsi);
        let mut action = masked;
        let mut cause = (masked != policy).then_some(Cause::Mask);
        if self.prior != 0.0 && self.allowed[own] {
            let prior = self.prior;
            let boosted = best_by(
                scores.len(),
                |a| self.allowed[a],
                |a| scores[a] + if a == own { prior } else { 0.0 },
            );
            if boosted != action {
                action = boosted;
                cause = (action != policy).then_some(cause.unwrap_or(Cause::Prior));
            }
        }
        if self.keep
            && action != own
            && self.allowed[own]
            && self.centre_captures(pose, command, own)
        {
            action = own;
            cause = (action != policy).then_some(cause.unwrap_or(Cause::Keep));
        }
        Decision {
            action,
            policy,
            cause,
            no_safe_action,
        }
    }

    /// Which maneuvers the walls allow at `pose` (with `command` in flight, rolling) and
    /// bearing `dpsi`, into [`Self::allowed`]; `false` where none passed the test and
    /// every one is let through.
    fn judge(&mut self, pose: BankedPose, command: f64, dpsi: f64, raw: Option<&[f32]>) -> bool {
        match &self.walls {
            Walls::Instant(_, at) if raw.is_some() => {
                let m = &raw.expect("checked")[*at..*at + self.margins.len()];
                for (dst, &v) in self.margins.iter_mut().zip(m) {
                    *dst = f64::from(v);
                }
            }
            Walls::Instant(w, _) => {
                let p = Pose {
                    x: pose.x,
                    z: pose.z,
                    psi: pose.psi,
                };
                w.margins_after(p, &mut self.margins);
            }
            Walls::Rolling { slowest, .. } if slowest.surely_clear(&pose) => {
                self.allowed.fill(true);
                return true;
            }
            Walls::Rolling { slowest, .. } => slowest.margins(pose, command, &mut self.margins),
        }
        for (ok, &m) in self.allowed.iter_mut().zip(&self.margins) {
            *ok = m >= 0.0;
        }
        if let Walls::Rolling { slowest, .. } = &self.walls {
            let own = self.pursuit.action_for(dpsi);
            if !self.allowed[own] && self.capture_by(slowest, pose, command, own).is_some() {
                self.allowed[own] = true;
            }
        }
        let any = self.allowed.contains(&true);
        if !any {
            self.allowed.fill(true);
        }
        any
    }

    /// The maneuvers the walls allow at `pose` with `command` in flight and bearing
    /// `dpsi` to the target, and whether any passed the test (where none did, all are
    /// let through).
    pub fn allowed_at(&mut self, pose: BankedPose, command: f64, dpsi: f64) -> (&[bool], bool) {
        let any = self.judge(pose, command, dpsi, None);
        (&self.allowed, any)
    }

    /// The pose in the walls' frame and the bearing to the target of raw row `raw`:
    /// the area position (instant) or the target-relative one with the target at the
    /// area's centre (rolling, a single target).
    fn pose_of(&self, raw: &[f32]) -> (BankedPose, f64) {
        let (d, psi_t, psi) = (f64::from(raw[0]), f64::from(raw[1]), f64::from(raw[2]));
        let dpsi = bearing(psi_t, psi);
        let pose = match self.walls {
            Walls::Instant(..) => BankedPose {
                x: f64::from(raw[3]),
                z: f64::from(raw[4]),
                psi,
                bank: 0.0,
            },
            // ψ_T is the azimuth UAV → target, (cos ψ, −sin ψ); the target is the origin.
            Walls::Rolling { .. } => BankedPose {
                x: -d * psi_t.cos(),
                z: d * psi_t.sin(),
                psi,
                bank: f64::from(raw[self.bank_at]),
            },
        };
        (pose, dpsi)
    }

    /// Whether pursuit flown on from maneuver `first` by the centre aircraft captures
    /// the target (the keep rule).
    fn centre_captures(&self, pose: BankedPose, command: f64, first: usize) -> bool {
        match &self.walls {
            Walls::Rolling { centre, .. } => {
                self.capture_by(centre, pose, command, first).is_some()
            }
            Walls::Instant(..) => false,
        }
    }

    /// Decisions to capture when maneuver `first` is flown from `pose` (the target at
    /// the origin) with the bank `pending` in flight, and pursuit after it, by the
    /// slowest aircraft of the ranges; `None` when the flight leaves the area (at a
    /// decision's end, as the episode does) or flies the episode's limit. `None`
    /// without roll dynamics.
    pub fn pursuit_capture(&self, pose: BankedPose, pending: f64, first: usize) -> Option<u32> {
        match &self.walls {
            Walls::Rolling { slowest, .. } => self.capture_by(slowest, pose, pending, first),
            Walls::Instant(..) => None,
        }
    }

    /// [`Self::pursuit_capture`] flown by the aircraft at the centre of the ranges.
    pub fn centre_pursuit_capture(
        &self,
        pose: BankedPose,
        pending: f64,
        first: usize,
    ) -> Option<u32> {
        match &self.walls {
            Walls::Rolling { centre, .. } => self.capture_by(centre, pose, pending, first),
            Walls::Instant(..) => None,
        }
    }

    fn capture_by(
        &self,
        walls: &RollingWallLookahead,
        pose: BankedPose,
        pending: f64,
        first: usize,
    ) -> Option<u32> {
        let banks = walls.banks();
        let (mut p, mut pending, mut a) = (pose, pending, first);
        for k in 1..=self.horizon {
            walls.fly_decision(&mut p, pending, banks[a]);
            pending = banks[a];
            if p.x.hypot(p.z) <= self.d_min {
                return Some(k);
            }
            if !walls.inside(&p) {
                return None;
            }
            // The target is the origin: the azimuth UAV → target of (cos ψ, −sin ψ).
            a = self.pursuit.action_for(bearing(p.z.atan2(-p.x), p.psi));
        }
        None
    }
}

/// Adds an episode's (decided, changed) to `c`.
fn count_episode(c: &mut Interventions, (decided, changed): (bool, bool)) {
    c.episodes += u64::from(decided);
    c.episodes_changed += u64::from(decided && changed);
}

/// The first maneuver with the best score among those `ok` admits.
fn best(scores: &[f64], ok: impl Fn(usize) -> bool) -> usize {
    best_by(scores.len(), ok, |a| scores[a])
}

fn best_by(n: usize, ok: impl Fn(usize) -> bool, score: impl Fn(usize) -> f64) -> usize {
    let mut b: Option<usize> = None;
    for a in (0..n).filter(|&a| ok(a)) {
        if b.is_none_or(|b| score(a) > score(b)) {
            b = Some(a);
        }
    }
    b.expect("some maneuver is admitted")
}

/// A policy that scores every maneuver (Q-values, or a baseline's preference), so a
/// [`SafetyFilter`] can choose among the allowed ones.
pub trait Scorer {
    /// Env `env` starts an episode (as [`Policy::begin_episode`]).
    fn begin_episode(&mut self, _env: usize) {}
    /// Writes the `[n, A]` scores of every env's maneuvers into `out`, row-major.
    fn scores(&mut self, obs: &Observations, out: &mut [f64]) -> anyhow::Result<()>;
    /// Name for reports.
    fn name(&self) -> String;
}

/// A scoring policy behind a safety filter (none: the policy's own best score).
pub struct Filtered {
    inner: Box<dyn Scorer>,
    filter: Option<SafetyFilter>,
    actions: usize,
    scores: Vec<f64>,
    name: String,
}

impl Filtered {
    /// `inner` (scoring `actions` maneuvers) behind `filter`, reported as `name`.
    pub fn new(
        inner: Box<dyn Scorer>,
        filter: Option<SafetyFilter>,
        actions: usize,
        name: String,
    ) -> Filtered {
        Filtered {
            inner,
            filter,
            actions,
            scores: Vec::new(),
            name,
        }
    }

    /// The filter, if any.
    pub fn filter(&self) -> Option<&SafetyFilter> {
        self.filter.as_ref()
    }
}

impl Policy for Filtered {
    fn begin_episode(&mut self, env: usize) {
        self.inner.begin_episode(env);
        if let Some(f) = &mut self.filter {
            f.begin_episode(env);
        }
    }

    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        let k = self.actions;
        self.scores.resize(obs.n * k, 0.0);
        self.inner.scores(obs, &mut self.scores)?;
        for (i, a) in actions.iter_mut().enumerate().take(obs.n) {
            let s = &self.scores[i * k..(i + 1) * k];
            *a = match &mut self.filter {
                // An idle env's action is never flown: not a decision to count.
                Some(f) if obs.active.get(i).copied().unwrap_or(true) => {
                    f.choose(i, obs.raw_row(i), s, None).action
                }
                _ => best(s, |_| true),
            };
        }
        Ok(())
    }

    fn name(&self) -> String {
        self.name.clone()
    }

    fn interventions(&self) -> Option<(String, Interventions)> {
        self.filter
            .as_ref()
            .map(|f| (f.describe(), f.interventions()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Encoding};
    use rand::{Rng, SeedableRng};
    use std::f64::consts::TAU;

    /// configs/f16.yaml's task with its roll ranges shrunk to their slowest aircraft:
    /// the one the rolling test flies, so the env flies it too.
    fn slowest_roll_task() -> Task {
        let mut c = Config::default();
        c.scenario.roll.enabled = true;
        c.scenario.roll.tau_s = [0.16; 2];
        c.scenario.roll.max_rate_deg_s = [85.0; 2];
        c.scenario.roll.delay_s = [0.34; 2];
        c.observation.encoding = Encoding::Area;
        Task::from_config(&c)
    }

    fn instant_task() -> Task {
        let mut c = Config::default();
        c.observation.encoding = Encoding::Area;
        c.observation.maneuver_margins_m = Some(1000.0);
        Task::from_config(&c)
    }

    /// A pose within 4 km of a wall, any heading.
    fn near_a_wall(rng: &mut impl Rng, half: f64) -> (f64, f64, f64) {
        let along = rng.gen_range(-1.0..1.0) * half;
        let across =
            (half - rng.gen_range(0.0..4000.0)) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let (x, z) = if rng.gen_bool(0.5) {
            (along, across)
        } else {
            (across, along)
        };
        (x, z, rng.gen_range(0.0..TAU))
    }

    fn azimuth_to_origin(p: &BankedPose) -> f64 {
        p.z.atan2(-p.x)
    }

    /// Recursive feasibility for the aircraft the rolling test flies: from every state
    /// where some maneuver passes the test, every maneuver it allows leaves a state
    /// where one passes again (flown by that aircraft, with the command in flight).
    #[test]
    fn rolling_every_allowed_maneuver_leaves_a_state_with_an_allowed_one() {
        let task = slowest_roll_task();
        let mut f = SafetyFilter::new(&task, WallTest::Rolling, 0.0, false).unwrap();
        let fly = RollingWallLookahead::of(&task).unwrap();
        let banks = fly.banks().to_vec();
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let (mut admitted, mut steps, mut rescued_own) = (0, 0, 0);
        for _ in 0..400 {
            let (x, z, psi) = near_a_wall(&mut rng, task.half);
            let bank = banks[rng.gen_range(0..banks.len())] * rng.gen_range(0.0..1.0);
            let command = banks[rng.gen_range(0..banks.len())];
            let pose = BankedPose { x, z, psi, bank };
            let dpsi = bearing(azimuth_to_origin(&pose), psi);
            let (allowed, any) = f.allowed_at(pose, command, dpsi);
            if !any {
                continue;
            }
            admitted += 1;
            let allowed = allowed.to_vec();
            let mut margins = vec![0.0; banks.len()];
            fly.margins(pose, command, &mut margins);
            for a in (0..banks.len()).filter(|&a| allowed[a]) {
                rescued_own += usize::from(margins[a] < 0.0);
                let mut next = pose;
                fly.fly_decision(&mut next, command, banks[a]);
                if next.x.hypot(next.z) <= task.d_min {
                    continue;
                }
                let d = bearing(azimuth_to_origin(&next), next.psi);
                let (_, again) = f.allowed_at(next, banks[a], d);
                assert!(
                    again,
                    "{pose:?} with {command} in flight, maneuver {a} -> {next:?}"
                );
                steps += 1;
            }
        }
        assert!(
            admitted > 200 && steps > 600,
            "{admitted} states, {steps} steps"
        );
        assert!(
            rescued_own > 0,
            "no pursuit choice allowed by its continuation alone"
        );
    }

    /// The same for the instant bank: the hard-turn circle being flown stays one.
    #[test]
    fn instant_every_allowed_maneuver_leaves_a_state_with_an_allowed_one() {
        let task = instant_task();
        let mut f = SafetyFilter::new(&task, WallTest::Instant, 0.0, false).unwrap();
        let w = task.wall_lookahead().unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(12);
        let mut steps = 0;
        for _ in 0..2000 {
            let (x, z, psi) = near_a_wall(&mut rng, task.half);
            let pose = BankedPose {
                x,
                z,
                psi,
                bank: 0.0,
            };
            let (allowed, any) = f.allowed_at(pose, 0.0, 0.0);
            if !any {
                continue;
            }
            let allowed = allowed.to_vec();
            for (a, &omega) in w.omegas().iter().enumerate().filter(|&(a, _)| allowed[a]) {
                let n = w.fly(Pose { x, z, psi }, omega);
                let next = BankedPose {
                    x: n.x,
                    z: n.z,
                    psi: n.psi,
                    bank: 0.0,
                };
                assert!(f.allowed_at(next, 0.0, 0.0).1, "{pose:?}, maneuver {a}");
                steps += 1;
            }
        }
        assert!(steps > 3000, "{steps}");
    }

    /// A raw row of the rolling task for a pose (the target at the origin).
    fn raw_row(task: &Task, p: BankedPose) -> Vec<f32> {
        let mut raw = vec![0f32; task.observer.raw_dim()];
        raw[0] = p.x.hypot(p.z) as f32;
        raw[1] = azimuth_to_origin(&p) as f32;
        raw[2] = p.psi as f32;
        raw[3] = p.x as f32;
        raw[4] = p.z as f32;
        raw[task.observer.bank_at()] = p.bank as f32;
        raw
    }

    /// Each cause is counted where it changed the choice: the mask where the policy's
    /// best is forbidden, the prior where K outweighs the policy's margin over pursuit,
    /// the keep rule where pursuit's continuation captures; none in the open with no
    /// disagreement.
    #[test]
    fn each_change_is_counted_by_its_cause() {
        let task = slowest_roll_task();
        let open = BankedPose {
            x: -8000.0,
            z: 3000.0,
            psi: 0.3,
            bank: 0.0,
        };
        let raw = raw_row(&task, open);
        let own =
            PursuitPolicy::new(&task).action_for(bearing(f64::from(raw[1]), f64::from(raw[2])));
        let other = (own + 1) % task.maneuvers.len();
        let mut scores = vec![0.0; task.maneuvers.len()];
        scores[other] = 0.5;
        let mut plain = SafetyFilter::new(&task, WallTest::Rolling, 0.0, false).unwrap();
        let d = plain.decide(&raw, &scores, 0.0);
        assert_eq!(
            (d.action, d.cause),
            (other, None),
            "nothing forbidden in the open"
        );
        let mut prior = SafetyFilter::new(&task, WallTest::Rolling, 1.0, false).unwrap();
        let d = prior.decide(&raw, &scores, 0.0);
        assert_eq!(
            (d.action, d.policy, d.cause),
            (own, other, Some(Cause::Prior))
        );
        let mut keep = SafetyFilter::new(&task, WallTest::Rolling, 0.0, true).unwrap();
        let d = keep.decide(&raw, &scores, 0.0);
        assert_eq!(
            (d.action, d.cause),
            (own, Some(Cause::Keep)),
            "pursuit wins from the open"
        );
        // Heading straight at the North wall: somewhere between 1 and 4 km from it
        // flying on is forbidden while a turn is not.
        let mut straight = vec![0.0; task.maneuvers.len()];
        straight[0] = 1.0;
        let masked = (10..40).find_map(|k| {
            let wall = BankedPose {
                x: task.half - 100.0 * f64::from(k),
                z: 0.0,
                psi: 0.0,
                bank: 0.0,
            };
            let d = plain.choose(0, &raw_row(&task, wall), &straight, Some(0.0));
            (d.cause == Some(Cause::Mask)).then_some(d)
        });
        let d = masked.expect("flying on is forbidden near the wall");
        assert!(d.action != 0 && !d.no_safe_action);
        let c = plain.interventions();
        assert_eq!((c.by_mask, c.changed(), c.by_prior), (1, 1, 0));
    }

    /// The instant filter decides as the trainer's mask reads the observation: a
    /// maneuver is allowed exactly where its encoded margin is ≥ 0 (or none is).
    #[test]
    fn the_instant_filter_allows_what_the_encoded_margins_allow() {
        let task = instant_task();
        let mut f = SafetyFilter::new(&task, WallTest::Instant, 0.0, false).unwrap();
        let o = task.observer;
        let (at, n) = (o.margins_at(), o.margins_dim());
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let mut forbidden = 0;
        for _ in 0..3000 {
            let (x, z, psi) = near_a_wall(&mut rng, task.half);
            let mut raw64 = vec![0.0; o.raw_dim()];
            let c = crate::sim::scenario::Conditions::default();
            o.raw((x, z, psi), (0.0, 0.0), &c, 0, &mut raw64);
            let raw: Vec<f32> = raw64.iter().map(|&v| v as f32).collect();
            let mut enc = vec![0f32; o.dim()];
            o.encode(&raw64, &mut enc);
            let m = &enc[at..at + n];
            let any = m.iter().any(|&v| v >= 0.0);
            let d = f.decide(&raw, &vec![0.0; n], 0.0);
            assert_eq!(!any, d.no_safe_action);
            for (a, (&ok, &margin)) in f.allowed.iter().zip(m).enumerate() {
                assert_eq!(ok, margin >= 0.0 || !any, "{raw:?} maneuver {a}");
                forbidden += usize::from(!ok);
            }
        }
        assert!(forbidden > 300, "{forbidden}");
    }
}
