//! The vectorised batch of route-guidance envs (SPEC §7).
//!
//! A batch of `n` environments is a struct of arrays stepped in lockstep. Each env
//! draws its starts from its own RNG stream (or from a fixed list, for evaluation),
//! resets itself when its episode ends, and reports the final observation of the
//! finished episode apart from the first observation of the next one, with
//! termination and time-limit truncation kept apart. What an episode is (starts,
//! success, reward) is [`crate::sim::task`]'s.

use crate::config::{Integrator, Potential, RoutePotential};
use crate::seeding::{stream_rng, Domain};
use crate::sim::angles::wrap_2pi;
use crate::sim::flight::{self, arc_displacement, Controls, FlightState};
use crate::sim::mission::Zone;
use crate::sim::observation::Observations;
use crate::sim::roll::{BankedPose, Piece};
use crate::sim::scenario::Conditions;
use crate::sim::task::{Outcome, Start, Task};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Where a batch's episodes start.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Starts {
    /// Env i draws every start from its own stream (training).
    Streams(Vec<ChaCha8Rng>),
    /// Episodes take the next start of a fixed list; envs go idle when it runs out
    /// (evaluation: the same episodes whatever the batch size).
    List { starts: Vec<Start>, next: usize },
}

/// How one episode ended, as reported by [`EnvBatch::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeEnd {
    pub env: usize,
    pub outcome: Outcome,
    pub ret: f64,
    pub steps: u32,
    /// Index of the start in a [`Starts::List`], else the env's episode counter.
    pub episode: usize,
    /// Final position (North, East, m) and heading (rad) before the reset.
    pub north: f64,
    pub east: f64,
    pub psi: f64,
    /// The episode's scenario conditions (ψ_f, wind).
    pub cond: Conditions,
    /// Final bank and roll rate, rad and rad/s (zero without roll dynamics).
    pub attitude: (f64, f64),
    /// The waypoint the episode was flying to at its end (0 without a route): the
    /// waypoints captured before it, and the last one too on a success.
    pub leg: usize,
}

/// Per-env results of one lockstep step. Rows of idle envs are left untouched
/// and flagged in `valid`.
#[derive(Debug, Clone, Default)]
pub struct StepOut {
    pub valid: Vec<bool>,
    pub reward: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// Encoded observation reached by the step (before any reset), `[n, obs_dim]`.
    pub next_obs: Vec<f32>,
    pub finished: Vec<EpisodeEnd>,
}

/// Mutable state of the batch: struct of arrays, one slot per env.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BatchState {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub v: Vec<f64>,
    pub theta: Vec<f64>,
    pub psi: Vec<f64>,
    pub dist: Vec<f64>,
    /// Potential of the shaping ([`Task::to_go`]); absent from checkpoints written
    /// before it existed, where it is the distance.
    #[serde(default)]
    pub togo: Vec<f64>,
    pub steps: Vec<u32>,
    pub ret: Vec<f64>,
    pub active: Vec<bool>,
    pub episode: Vec<usize>,
    /// Each env's episode conditions (ψ_f, wind); absent from checkpoints written
    /// before the scenarios existed, where they are zero.
    #[serde(default)]
    pub cond: Vec<Conditions>,
    /// Bank φ and the bank command in flight, rad (roll dynamics, SPEC §12.1; zero
    /// without, and absent from checkpoints written before it existed).
    #[serde(default)]
    pub bank: Vec<f64>,
    #[serde(default)]
    pub bank_cmd: Vec<f64>,
    /// The current waypoint of each env's route (SPEC §13.1; zero without a route,
    /// and absent from checkpoints written before routes existed).
    #[serde(default)]
    pub leg: Vec<usize>,
    pub starts: Starts,
}

/// When a finished env starts its next episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Autoreset {
    /// Within the step that ends the episode: `StepOut::next_obs` holds the final
    /// observation, the batch's own observations already the next episode's first
    /// (the trainer's mode; Gymnasium's `SAME_STEP`, SB3's `VecEnv`).
    #[default]
    SameStep,
    /// On the env's next step, which flies nothing: it returns the first observation
    /// of the new episode with reward 0 and both flags false (Gymnasium 1.x's default
    /// `NEXT_STEP`, what `SyncVectorEnv` does).
    NextStep,
}

/// `n` environments stepped in lockstep.
#[derive(Debug, Clone)]
pub struct EnvBatch {
    pub task: Task,
    pub state: BatchState,
    /// When finished envs reset; the trainer's `SameStep` unless set.
    pub autoreset: Autoreset,
    /// Under `NextStep`: env i finished and resets on its next step. Never set under
    /// `SameStep`, so it is not part of the checkpointed [`BatchState`].
    awaiting_reset: Vec<bool>,
    /// Raw observations `[n, raw_dim]` (`sim::observation`), for baselines and export.
    pub obs_raw: Vec<f32>,
    /// Encoded observations `[n, obs_dim]`, the critic's input.
    pub obs: Vec<f32>,
}

/// What one decision's flight did: stayed in the flight envelope, entered a zone.
struct Flown {
    in_envelope: bool,
    entered_zone: bool,
}

/// True when `piece` of a rolling track, begun `since` s into the decision and
/// drifting with the ground wind `wind` (North, East, m/s), comes inside `zone`: the
/// chord of a substep, moved by the wind at its ends, or the settled arc, exact in calm
/// air and in 25 m chords in wind ([`Zone::drifting_arc_enters`]).
fn piece_enters(zone: &Zone, piece: Piece, v: f64, since: f64, wind: Option<(f64, f64)>) -> bool {
    let (wx, wz) = wind.unwrap_or((0.0, 0.0));
    let drift = |t: f64| (wx * (since + t), wz * (since + t));
    match piece {
        Piece::Chord { from, to, t0, h } => {
            let (a, b) = (drift(t0), drift(t0 + h));
            zone.segment_enters((from.0 + a.0, from.1 + a.1), (to.0 + b.0, to.1 + b.1))
        }
        Piece::Arc {
            start,
            omega,
            t0,
            t,
        } => {
            let d = drift(t0);
            let start = (start.0 + d.0, start.1 + d.1, start.2);
            match wind {
                None => zone.arc_enters(start, v, omega, t),
                Some(w) => zone.drifting_arc_enters(start, v, omega, t, w, 25.0),
            }
        }
    }
}

impl EnvBatch {
    /// A training batch: env i draws from stream i of the run seed.
    pub fn with_streams(task: Task, n: usize, seed: u64) -> EnvBatch {
        let rngs = (0..n)
            .map(|i| stream_rng(seed, Domain::TrainEnvs, i as u64))
            .collect();
        Self::new(task, n, Starts::Streams(rngs))
    }

    /// An evaluation batch over a fixed list of starts.
    pub fn with_starts(task: Task, n: usize, starts: Vec<Start>) -> EnvBatch {
        Self::new(task, n, Starts::List { starts, next: 0 })
    }

    fn new(task: Task, n: usize, starts: Starts) -> EnvBatch {
        let z = || vec![0.0; n];
        let state = BatchState {
            x: z(),
            y: z(),
            z: z(),
            v: z(),
            theta: z(),
            psi: z(),
            dist: z(),
            togo: z(),
            steps: vec![0; n],
            ret: z(),
            active: vec![false; n],
            episode: vec![0; n],
            cond: vec![Conditions::default(); n],
            bank: z(),
            bank_cmd: z(),
            leg: vec![0; n],
            starts,
        };
        let mut b = Self::with_state(task, state);
        for i in 0..n {
            b.reset(i);
        }
        b
    }

    /// Restores a batch from saved state (checkpoint resume).
    pub fn from_state(task: Task, mut state: BatchState) -> EnvBatch {
        let n = state.x.len();
        state.cond.resize(n, Conditions::default());
        state.bank.resize(n, 0.0);
        state.bank_cmd.resize(n, 0.0);
        state.leg.resize(n, 0);
        if state.togo.len() != state.x.len() {
            state.togo = state.dist.clone();
        }
        let mut b = Self::with_state(task, state);
        for i in 0..b.len() {
            b.write_obs(i);
        }
        b
    }

    /// A batch around `state` with observation arrays of the right widths (unfilled).
    fn with_state(task: Task, state: BatchState) -> EnvBatch {
        let n = state.x.len();
        EnvBatch {
            obs_raw: vec![0.0; n * task.raw_dim()],
            obs: vec![0.0; n * task.obs_dim()],
            task,
            state,
            autoreset: Autoreset::SameStep,
            awaiting_reset: vec![false; n],
        }
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.state.x.len()
    }

    /// True for a batch of zero envs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The current observations, as policies see them.
    pub fn observations(&self) -> Observations<'_> {
        Observations {
            n: self.len(),
            steps: &self.state.steps,
            active: &self.state.active,
            raw: &self.obs_raw,
            raw_dim: self.task.raw_dim(),
            encoded: &self.obs,
            dim: self.task.obs_dim(),
        }
    }

    /// True while any env still has an episode to run.
    pub fn any_active(&self) -> bool {
        self.state.active.iter().any(|&a| a)
    }

    /// Current flight state of env i.
    pub fn flight_state(&self, i: usize) -> FlightState {
        let s = &self.state;
        FlightState {
            x: s.x[i],
            y: s.y[i],
            z: s.z[i],
            v: s.v[i],
            theta: s.theta[i],
            psi: s.psi[i],
        }
    }

    fn set_flight_state(&mut self, i: usize, f: &FlightState) {
        let s = &mut self.state;
        s.x[i] = f.x;
        s.y[i] = f.y;
        s.z[i] = f.z;
        s.v[i] = f.v;
        s.theta[i] = f.theta;
        s.psi[i] = wrap_2pi(f.psi);
    }

    /// Starts env i's next episode, or idles it when a start list is exhausted.
    fn reset(&mut self, i: usize) {
        let next = match &mut self.state.starts {
            Starts::Streams(rngs) => {
                let s = self.task.sample_training_start(&mut rngs[i]);
                self.state.episode[i] += usize::from(self.state.active[i]);
                Some(s)
            }
            Starts::List { starts, next } => {
                let s = starts.get(*next).copied();
                self.state.episode[i] = *next;
                *next += 1;
                s
            }
        };
        match next {
            Some(start) => self.begin(i, start),
            None => self.state.active[i] = false,
        }
    }

    /// Ends env i's episode now and starts the next one: from `start` if given, else
    /// from the env's stream or list (Gymnasium's `reset`, per env).
    pub fn restart(&mut self, i: usize, start: Option<Start>) {
        self.awaiting_reset[i] = false;
        match start {
            Some(s) => {
                self.state.episode[i] += usize::from(self.state.active[i]);
                self.begin(i, s);
            }
            None => self.reset(i),
        }
    }

    /// Gives env i a fresh stream, stream 0 of `seed` in the training domain: a
    /// one-env batch `with_streams(task, 1, seed)` draws the same starts. Returns false
    /// (and changes nothing) for a batch over a fixed start list.
    pub fn reseed(&mut self, i: usize, seed: u64) -> bool {
        match &mut self.state.starts {
            Starts::Streams(rngs) => {
                rngs[i] = stream_rng(seed, Domain::TrainEnvs, 0);
                true
            }
            Starts::List { .. } => false,
        }
    }

    /// Puts env i at `start` with θ = 0, v = v0 and a fresh step count and return.
    fn begin(&mut self, i: usize, start: Start) {
        let f = FlightState {
            x: start.x,
            y: 0.0,
            z: start.z,
            v: self.task.v0,
            theta: 0.0,
            psi: start.psi,
        };
        self.set_flight_state(i, &f);
        let s = &mut self.state;
        let (gx, gz) = self.task.goal(&start.cond, 0);
        let (dx, dz) = (start.x - gx, start.z - gz);
        s.dist[i] = dx.hypot(dz);
        s.togo[i] = match self.task.potential {
            Potential::Distance => {
                self.task
                    .mission_to_go((start.x, start.z, start.psi), s.dist[i], &start.cond, 0)
            }
            Potential::Dubins => self.task.to_go(dx, dz, start.psi, &start.cond),
        };
        s.cond[i] = self.task.scenario.complete(start.cond);
        s.leg[i] = 0;
        (s.bank[i], s.bank_cmd[i]) = (0.0, 0.0);
        s.steps[i] = 0;
        s.ret[i] = 0.0;
        s.active[i] = true;
        self.write_obs(i);
    }

    /// Bank and roll rate of env i (zero without roll dynamics).
    pub fn attitude(&self, i: usize) -> (f64, f64) {
        let s = &self.state;
        if self.task.scenario.roll.is_none() {
            return (0.0, 0.0);
        }
        let rate = s.cond[i].roll_model().roll_rate(s.bank[i], s.bank_cmd[i]);
        (s.bank[i], rate)
    }

    fn write_obs(&mut self, i: usize) {
        let (r, d) = (self.task.raw_dim(), self.task.obs_dim());
        let attitude = self.attitude(i);
        let s = &self.state;
        self.task.observer.observe(
            (s.x[i], s.z[i], s.psi[i]),
            attitude,
            &s.cond[i],
            s.leg[i],
            &mut self.obs_raw[i * r..(i + 1) * r],
            &mut self.obs[i * d..(i + 1) * d],
        );
    }

    /// Advances env i's flight by one decision under maneuver `a`: whether the state
    /// stayed in the model's domain and whether the track entered a zone. With wind the air-relative motion is flown as without
    /// and the ground position drifts by `W·Ts` (SPEC §10.2): exact for a constant
    /// wind, whatever the maneuver.
    fn fly(&mut self, i: usize, a: usize) -> Flown {
        let before = (self.state.x[i], self.state.z[i], self.state.psi[i]);
        let flown = if self.task.scenario.roll.is_some() {
            Flown {
                in_envelope: true,
                entered_zone: self.fly_rolling(i, a),
            }
        } else {
            Flown {
                in_envelope: self.fly_air(i, a),
                entered_zone: self.entered_zone(i, a, before),
            }
        };
        if self.task.scenario.wind.is_some() {
            let (wx, wz) = self.state.cond[i].wind_velocity();
            self.state.x[i] += wx * self.task.dt;
            self.state.z[i] += wz * self.task.dt;
        }
        flown
    }

    /// The air-relative part of [`Self::fly`] without roll dynamics: an exact arc for
    /// level maneuvers, RK4 otherwise.
    fn fly_air(&mut self, i: usize, a: usize) -> bool {
        let t = &self.task;
        let m = &t.maneuvers.maneuvers[a];
        let s = &mut self.state;
        if m.level && s.theta[i] == 0.0 && t.integrator == Integrator::Auto {
            let omega = m.turn_accel / s.v[i];
            let h0 = s.psi[i].sin_cos();
            let psi1 = s.psi[i] + omega * t.dt;
            let h1 = psi1.sin_cos();
            let (dx, dz) = arc_displacement(s.v[i], omega, t.dt, h0, h1);
            s.x[i] += dx;
            s.z[i] += dz;
            s.psi[i] = wrap_2pi(psi1);
            return true;
        }
        let c: Controls = m.controls;
        match flight::rk4(&self.flight_state(i), &c, t.g, t.dt, t.substeps) {
            Ok(f) => {
                self.set_flight_state(i, &f);
                true
            }
            Err(_) => false,
        }
    }

    /// The air-relative part of one decision under roll dynamics: the previous command
    /// for the delay, then maneuver `a`'s bank (a level coordinated turn: validated with
    /// the config). True when the ground track, wind drift included, came inside a
    /// no-fly zone (SPEC §13.2): exact on the settled arcs, chords of each substep while
    /// the bank moves (wrong, either way, by at most the bow of [`Piece::Chord`]: under
    /// a metre).
    fn fly_rolling(&mut self, i: usize, a: usize) -> bool {
        let t = &self.task;
        let s = &mut self.state;
        let m = s.cond[i].roll_model();
        let cmd = t.maneuvers.maneuvers[a].controls.gamma;
        let mut pose = BankedPose {
            x: s.x[i],
            z: s.z[i],
            psi: s.psi[i],
            bank: s.bank[i],
        };
        let h = t.scenario.roll.map_or(t.dt, |r| r.step);
        let delay = m.delay.min(t.dt);
        let wind = t.scenario.wind.map(|_| s.cond[i].wind_velocity());
        let zones = s.cond[i].mission.zones();
        let (v, mut entered) = (s.v[i], false);
        let mut leg = |pose: &mut BankedPose, cmd: f64, duration: f64, since: f64| {
            m.fly_traced(pose, cmd, v, t.g, duration, h, &mut |piece| {
                entered |= zones.iter().any(|z| piece_enters(z, piece, v, since, wind));
            });
        };
        if delay > 0.0 {
            leg(&mut pose, s.bank_cmd[i], delay, 0.0);
        }
        leg(&mut pose, cmd, t.dt - delay, delay);
        (s.x[i], s.z[i], s.psi[i]) = (pose.x, pose.z, wrap_2pi(pose.psi));
        (s.bank[i], s.bank_cmd[i]) = (pose.bank, cmd);
        entered
    }

    /// One lockstep step: env i flies `actions[i]`; finished envs reset themselves.
    /// `out` is resized to the batch and overwritten.
    pub fn step(&mut self, actions: &[usize], out: &mut StepOut) {
        let n = self.len();
        assert_eq!(actions.len(), n, "one action per env");
        out.valid.resize(n, false);
        out.reward.resize(n, 0.0);
        out.terminated.resize(n, false);
        out.truncated.resize(n, false);
        out.next_obs.resize(n * self.task.obs_dim(), 0.0);
        out.finished.clear();
        for (i, &a) in actions.iter().enumerate() {
            if self.awaiting_reset[i] {
                self.finish_next_step_reset(i, out);
                out.valid[i] = self.state.active[i];
            } else {
                out.valid[i] = self.state.active[i];
                if self.state.active[i] {
                    self.step_one(i, a, out);
                }
            }
        }
    }

    /// The step of a `NextStep` env after its episode ended: reset, reward 0, no flags.
    fn finish_next_step_reset(&mut self, i: usize, out: &mut StepOut) {
        self.restart(i, None);
        out.reward[i] = 0.0;
        out.terminated[i] = false;
        out.truncated[i] = false;
        let d = self.task.obs_dim();
        out.next_obs[i * d..(i + 1) * d].copy_from_slice(&self.obs[i * d..(i + 1) * d]);
    }

    /// True when env i's decision under maneuver `a` from `pose` (before it) came
    /// inside a no-fly zone anywhere along the flown arc (SPEC §13.2): exact for a
    /// level arc, chords of 25 m when the arc drifts in wind. The instant-bank path
    /// (zones need a library of level maneuvers, validated with the config); under roll
    /// dynamics [`Self::fly_rolling`] tests the zones on the rolling track.
    fn entered_zone(&self, i: usize, a: usize, pose: (f64, f64, f64)) -> bool {
        let s = &self.state;
        let zones = s.cond[i].mission.zones();
        if zones.is_empty() {
            return false;
        }
        let t = &self.task;
        let omega = t.maneuvers.maneuvers[a].turn_accel / s.v[i];
        let wind = t.scenario.wind.map(|_| s.cond[i].wind_velocity());
        zones.iter().any(|z| match wind {
            None => z.arc_enters(pose, s.v[i], omega, t.dt),
            Some(w) => z.drifting_arc_enters(pose, s.v[i], omega, t.dt, w, 25.0),
        })
    }

    fn step_one(&mut self, i: usize, a: usize, out: &mut StepOut) {
        let Flown {
            in_envelope,
            entered_zone,
        } = self.fly(i, a);
        let t = &self.task;
        let s = &mut self.state;
        let (gx, gz) = t.goal(&s.cond[i], s.leg[i]);
        let (dx, dz) = (s.x[i] - gx, s.z[i] - gz);
        let d = dx.hypot(dz);
        s.dist[i] = d;
        let togo_prev = s.togo[i];
        s.togo[i] = match t.potential {
            Potential::Distance => {
                t.mission_to_go((s.x[i], s.z[i], s.psi[i]), d, &s.cond[i], s.leg[i])
            }
            Potential::Dubins => t.to_go(dx, dz, s.psi[i], &s.cond[i]),
        };
        s.steps[i] += 1;
        let outcome = t.outcome(
            in_envelope,
            entered_zone,
            (s.x[i], s.z[i], s.psi[i]),
            s.leg[i],
            s.steps[i],
            &s.cond[i],
        );
        // A decision that fails (walls, a zone) captures nothing.
        let r = if t.captures(s.leg[i], d) && matches!(outcome, None | Some(Outcome::Timeout)) {
            s.leg[i] += 1;
            let (gx, gz) = t.goal(&s.cond[i], s.leg[i]);
            s.dist[i] = (s.x[i] - gx).hypot(s.z[i] - gz);
            let next = t.mission_to_go((s.x[i], s.z[i], s.psi[i]), s.dist[i], &s.cond[i], s.leg[i]);
            // The progress is paid to the potential the step ends on: the restarted one
            // on a route potential, the captured waypoint's on a leg potential (SPEC
            // §13.1); then the bonus.
            let paid = match t.scenario.route.map(|r| r.potential) {
                Some(RoutePotential::Route) => next,
                _ => s.togo[i],
            };
            s.togo[i] = next;
            t.reward(outcome, togo_prev, paid) + t.scenario.route.map_or(0.0, |r| r.bonus)
        } else {
            t.reward(outcome, togo_prev, s.togo[i])
        };
        s.ret[i] += r;
        out.reward[i] = r as f32;
        out.terminated[i] = matches!(outcome, Some(o) if o != Outcome::Timeout);
        out.truncated[i] = outcome == Some(Outcome::Timeout);
        self.write_obs(i);
        let d = self.task.obs_dim();
        out.next_obs[i * d..(i + 1) * d].copy_from_slice(&self.obs[i * d..(i + 1) * d]);
        if let Some(outcome) = outcome {
            out.finished.push(EpisodeEnd {
                env: i,
                outcome,
                ret: self.state.ret[i],
                steps: self.state.steps[i],
                episode: self.state.episode[i],
                north: self.state.x[i],
                east: self.state.z[i],
                psi: self.state.psi[i],
                cond: self.state.cond[i],
                attitude: self.attitude(i),
                leg: self.state.leg[i],
            });
            match self.autoreset {
                Autoreset::SameStep => self.reset(i),
                Autoreset::NextStep => self.awaiting_reset[i] = true,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Shaping};
    use crate::sim::task::episode_starts;
    use std::f64::consts::{PI, TAU};

    /// The default task without the step cost: the paper's reward, eq. 8–9.
    fn task() -> Task {
        let mut c = Config::default();
        c.reward.step_cost = 0.0;
        Task::from_config(&c)
    }

    #[test]
    fn rewards_on_hand_computed_geometry() {
        let mut t = task();
        // 200 m closer in one 1 s step at v_max 200 m/s: progress 1.
        assert!((t.shaping_reward(10_000.0, 9_800.0) - 1.0).abs() < 1e-12);
        assert!((t.shaping_reward(10_000.0, 10_100.0) + 0.5).abs() < 1e-12);
        t.shaping = Shaping::Paper;
        assert!((t.shaping_reward(10_000.0, 9_800.0) - 1.0).abs() < 1e-12);
        assert!((t.shaping_reward(10_000.0, 10_000.0) - 0.5).abs() < 1e-12);
        assert!(t.shaping_reward(10_000.0, 10_200.0).abs() < 1e-12);
    }

    #[test]
    fn the_step_cost_is_paid_on_every_non_terminal_step_only() {
        let mut c = Config::default();
        c.reward.step_cost = 0.8;
        let t = Task::from_config(&c);
        assert!((t.shaping_reward(10_000.0, 9_800.0) - 0.2).abs() < 1e-12);
        assert!(
            (t.shaping_reward(10_000.0, 10_000.0) + 0.8).abs() < 1e-12,
            "circling costs c"
        );
        // 1.5 km South heading North: two costed steps, then the plain success reward.
        let mut b = EnvBatch::with_starts(t, 1, vec![Start::at(-1500.0, 0.0, 0.0)]);
        let mut out = StepOut::default();
        b.step(&[0], &mut out);
        assert!((out.reward[0] - 0.2).abs() < 1e-6);
        b.step(&[0], &mut out);
        b.step(&[0], &mut out);
        assert_eq!(out.finished[0].outcome, Outcome::Success);
        assert_eq!(out.reward[0], 1.0);
        assert!((out.finished[0].ret - 1.4).abs() < 1e-9);
    }

    /// Roll dynamics in the instant limit (no lag, no delay, a rate limit far above
    /// any bank change in one substep) fly SPEC §1's trajectories to within 1 m over
    /// whole episodes; the realistic F-16 fit drifts from them.
    #[test]
    fn instant_roll_dynamics_reproduce_the_point_mass_within_a_metre() {
        let plain = Task::from_config(&Config::default());
        let rolling = |tau: f64, rate: f64, delay: f64| {
            let mut c = Config::default();
            c.scenario.roll.enabled = true;
            c.scenario.roll.tau_s = [tau, tau];
            c.scenario.roll.max_rate_deg_s = [rate, rate];
            c.scenario.roll.delay_s = [delay, delay];
            Task::from_config(&c)
        };
        let starts: Vec<Start> = (0..8)
            .map(|k| {
                Start::at(
                    -20_000.0 + 5000.0 * k as f64,
                    15_000.0 - 4000.0 * k as f64,
                    k as f64,
                )
            })
            .collect();
        let fly = |t: Task| {
            let mut b = EnvBatch::with_starts(t, 8, starts.clone());
            let mut out = StepOut::default();
            let mut track = vec![];
            for k in 0..150 {
                let actions: Vec<usize> = (0..8).map(|i| (k / 7 + i) % 5).collect();
                b.step(&actions, &mut out);
                track.push((b.state.x.clone(), b.state.z.clone(), b.state.active.clone()));
            }
            track
        };
        let (a, b) = (fly(plain), fly(rolling(0.0, 1e9, 0.0)));
        let mut worst: f64 = 0.0;
        for (p, q) in a.iter().zip(&b) {
            assert_eq!(p.2, q.2, "the same episodes end");
            for i in 0..8 {
                worst = worst.max((p.0[i] - q.0[i]).hypot(p.1[i] - q.1[i]));
            }
        }
        assert!(worst < 1.0, "{worst} m");
        let f16 = fly(rolling(0.12, 97.0, 0.27));
        let drift = (0..8).map(|i| (a[20].0[i] - f16[20].0[i]).hypot(a[20].1[i] - f16[20].1[i]));
        assert!(
            drift.fold(0.0, f64::max) > 50.0,
            "a real roll lag moves the track"
        );
    }

    #[test]
    fn the_bank_and_roll_rate_are_observed_and_reset_each_episode() {
        let mut c = Config::default();
        c.scenario.roll.enabled = true;
        let t = Task::from_config(&c);
        let at = t.observer.bank_at();
        assert_eq!(
            &t.observer.raw_fields()[at..],
            ["bank_rad", "roll_rate_rad_s"]
        );
        let mut b = EnvBatch::with_starts(t, 1, vec![Start::at(-10_000.0, 0.0, 0.0)]);
        let hard = (1.0f64 / 3.0).acos();
        let mut out = StepOut::default();
        b.step(&[1], &mut out);
        // After 1 s of hard right from level: 0.27 s of delay, then the ramp at 97°/s.
        let bank = b.obs_raw[at] as f64;
        assert!(bank > 0.5 * hard && bank < hard, "{bank}");
        let rate = b.obs_raw[at + 1] as f64;
        assert!(rate > 0.0 && rate <= 97f64.to_radians() + 1e-6, "{rate}");
        let d = b.task.obs_dim();
        assert!((out.next_obs[d - 2] as f64 - bank / std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        b.restart(0, Some(Start::at(5000.0, 0.0, 1.0)));
        assert_eq!(
            (b.state.bank[0], b.state.bank_cmd[0]),
            (0.0, 0.0),
            "level at a start"
        );
    }

    fn batch_at(x: f64, z: f64, psi: f64) -> EnvBatch {
        EnvBatch::with_starts(task(), 1, vec![Start::at(x, z, psi)])
    }

    #[test]
    fn flying_at_the_target_succeeds_with_the_success_reward() {
        // 1.5 km South of the target, heading North: success after 3 steps (D ≤ 1000 m).
        let mut b = batch_at(-1500.0, 0.0, 0.0);
        let mut out = StepOut::default();
        b.step(&[0], &mut out);
        assert!((out.reward[0] - 1.0).abs() < 1e-6 && !out.terminated[0]);
        b.step(&[0], &mut out);
        b.step(&[0], &mut out);
        assert_eq!(out.finished.len(), 1);
        assert_eq!(out.finished[0].outcome, Outcome::Success);
        assert_eq!(out.finished[0].steps, 3);
        assert!(out.terminated[0] && !out.truncated[0]);
        assert_eq!(out.reward[0], 1.0);
        assert!(!b.any_active(), "the one-start list is exhausted");
    }

    #[test]
    fn leaving_the_area_is_a_terminal_failure() {
        // 100 m inside the North edge, heading North.
        let mut b = batch_at(24_900.0, 0.0, 0.0);
        let mut out = StepOut::default();
        b.step(&[0], &mut out);
        assert_eq!(out.finished[0].outcome, Outcome::LeftArea);
        assert!(out.terminated[0] && !out.truncated[0]);
        assert_eq!(out.reward[0], 0.0);
    }

    #[test]
    fn time_limit_is_truncation_not_termination() {
        let mut cfg = Config::default();
        cfg.env.max_steps = 5;
        cfg.reward.step_cost = 0.0;
        let t = Task::from_config(&cfg);
        // Heading East from 10 km South: never arrives in 5 steps.
        let mut b = EnvBatch::with_starts(t, 1, vec![Start::at(-10_000.0, 0.0, 1.5 * PI)]);
        let mut out = StepOut::default();
        for _ in 0..5 {
            b.step(&[0], &mut out);
        }
        assert_eq!(out.finished[0].outcome, Outcome::Timeout);
        assert!(out.truncated[0] && !out.terminated[0]);
        let r = out.reward[0];
        assert!(
            r < 0.0 && r > -0.1,
            "time-out keeps the shaping reward: {r}"
        );
    }

    #[test]
    fn starts_avoid_the_success_disk_and_fill_the_area() {
        let t = task();
        let mut rng = stream_rng(3, Domain::TrainEnvs, 0);
        for _ in 0..10_000 {
            let s = t.sample_start(&mut rng);
            assert!(s.x.hypot(s.z) > t.d_min);
            assert!(s.x.abs() <= t.half && s.z.abs() <= t.half);
            assert!((0.0..TAU).contains(&s.psi));
        }
    }

    fn run(b: &mut EnvBatch, steps: usize) -> Vec<(usize, Outcome, u32, u64)> {
        let n = b.len();
        let mut out = StepOut::default();
        let mut ends = vec![];
        for k in 0..steps {
            let actions: Vec<usize> = (0..n).map(|i| (k / 7 + i) % 5).collect();
            b.step(&actions, &mut out);
            for e in &out.finished {
                ends.push((e.env, e.outcome, e.steps, e.ret.to_bits()));
            }
        }
        ends
    }

    #[test]
    fn same_seed_same_episodes_different_seed_different() {
        let a = run(&mut EnvBatch::with_streams(task(), 4, 9), 3000);
        let b = run(&mut EnvBatch::with_streams(task(), 4, 9), 3000);
        let c = run(&mut EnvBatch::with_streams(task(), 4, 10), 3000);
        assert!(!a.is_empty());
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn batch_of_n_equals_n_single_envs() {
        let mut cfg = Config::default();
        cfg.env.max_steps = 200;
        let t = Task::from_config(&cfg);
        let n = 5;
        let mut batch = EnvBatch::with_streams(t.clone(), n, 4);
        let mut out = StepOut::default();
        let mut singles: Vec<EnvBatch> = (0..n)
            .map(|i| {
                let mut s = EnvBatch::with_streams(t.clone(), n, 4);
                // Keep only env i: a one-env batch on stream i.
                s.state = slice_state(&s.state, i);
                EnvBatch::from_state(t.clone(), s.state)
            })
            .collect();
        let mut single_out = StepOut::default();
        let (mut ends, mut truncations) = (0, 0);
        for k in 0..1500 {
            let actions: Vec<usize> = (0..n).map(|i| (k * 3 + i * 11) % 5).collect();
            batch.step(&actions, &mut out);
            for (i, s) in singles.iter_mut().enumerate() {
                s.step(&[actions[i]], &mut single_out);
                assert_eq!(s.obs[..], batch.obs[i * 3..i * 3 + 3]);
                assert_eq!(s.obs_raw[..], batch.obs_raw[i * 3..i * 3 + 3]);
                assert_eq!(single_out.valid[0], out.valid[i]);
                assert_eq!(single_out.reward[0], out.reward[i]);
                assert_eq!(single_out.terminated[0], out.terminated[i]);
                assert_eq!(single_out.truncated[0], out.truncated[i]);
                assert_eq!(single_out.next_obs[..], out.next_obs[i * 3..i * 3 + 3]);
                let mine: Vec<EpisodeEnd> = out
                    .finished
                    .iter()
                    .filter(|e| e.env == i)
                    .copied()
                    .collect();
                let theirs: Vec<EpisodeEnd> = single_out
                    .finished
                    .iter()
                    .map(|e| EpisodeEnd { env: i, ..*e })
                    .collect();
                assert_eq!(mine, theirs, "env {i} at step {k}");
                ends += mine.len();
                truncations += usize::from(out.truncated[i]);
            }
        }
        // The comparison saw episodes end, time-outs among them.
        assert!(
            ends > 20 && truncations > 0,
            "{ends} ends, {truncations} time-outs"
        );
    }

    fn slice_state(s: &BatchState, i: usize) -> BatchState {
        let Starts::Streams(rngs) = &s.starts else {
            unreachable!()
        };
        BatchState {
            x: vec![s.x[i]],
            y: vec![s.y[i]],
            z: vec![s.z[i]],
            v: vec![s.v[i]],
            theta: vec![s.theta[i]],
            psi: vec![s.psi[i]],
            dist: vec![s.dist[i]],
            togo: vec![s.togo[i]],
            steps: vec![s.steps[i]],
            ret: vec![s.ret[i]],
            active: vec![s.active[i]],
            episode: vec![s.episode[i]],
            cond: vec![s.cond[i]],
            bank: vec![s.bank[i]],
            bank_cmd: vec![s.bank_cmd[i]],
            leg: vec![s.leg[i]],
            starts: Starts::Streams(vec![rngs[i].clone()]),
        }
    }

    #[test]
    fn closed_form_and_rk4_batches_agree() {
        let mut cfg = Config::default();
        let mut a = EnvBatch::with_streams(Task::from_config(&cfg), 3, 5);
        cfg.env.integrator = Integrator::Rk4;
        let mut b = EnvBatch::with_streams(Task::from_config(&cfg), 3, 5);
        let (mut oa, mut ob) = (StepOut::default(), StepOut::default());
        for k in 0..100 {
            let act = [k % 5, (k / 3) % 5, 2];
            a.step(&act, &mut oa);
            b.step(&act, &mut ob);
        }
        for i in 0..3 {
            assert!((a.state.x[i] - b.state.x[i]).abs() < 0.05);
            assert!((a.state.z[i] - b.state.z[i]).abs() < 0.05);
        }
    }

    /// Per-env episode summaries (outcome, steps, return) of `n_steps` lockstep steps
    /// under a fixed action pattern.
    fn episodes(b: &mut EnvBatch, n_steps: usize) -> Vec<(usize, Outcome, u32, f64)> {
        let mut out = StepOut::default();
        let mut ends = vec![];
        for k in 0..n_steps {
            let acts: Vec<usize> = (0..b.len()).map(|i| (k / 7 + i) % 3).collect();
            b.step(&acts, &mut out);
            ends.extend(
                out.finished
                    .iter()
                    .map(|e| (e.env, e.outcome, e.steps, e.ret)),
            );
        }
        ends
    }

    #[test]
    fn next_step_autoreset_flies_the_same_episodes_with_one_reset_step_between() {
        let mut c = Config::default();
        c.env.max_steps = 40;
        let t = Task::from_config(&c);
        let mut same = EnvBatch::with_streams(t.clone(), 1, 9);
        let mut next = EnvBatch::with_streams(t, 1, 9);
        next.autoreset = Autoreset::NextStep;
        let mut out = StepOut::default();
        let (mut a, mut b) = (vec![], vec![]);
        let mut resets = 0;
        while a.len() < 6 {
            same.step(&[2], &mut out);
            a.extend(out.finished.iter().map(|e| (e.outcome, e.steps, e.ret)));
        }
        let mut ended = false;
        while b.len() < 6 {
            next.step(&[2], &mut out);
            if ended {
                // The reset step: nothing flown, no reward, the next episode's start.
                assert!(out.finished.is_empty() && out.reward[0] == 0.0);
                assert!(!out.terminated[0] && !out.truncated[0]);
                assert_eq!(&out.next_obs[..], &next.obs[..]);
                assert_eq!(next.state.steps[0], 0);
                resets += 1;
            }
            ended = !out.finished.is_empty();
            b.extend(out.finished.iter().map(|e| (e.outcome, e.steps, e.ret)));
            if ended {
                assert_eq!(
                    &out.next_obs[..],
                    &next.obs[..],
                    "the final observation stays"
                );
            }
        }
        assert_eq!(a, b);
        assert_eq!(resets, 5);
    }

    #[test]
    fn reseeding_env_i_gives_the_episodes_of_a_one_env_batch_with_that_seed() {
        let t = Task::from_config(&Config::default());
        let mut one = EnvBatch::with_streams(t.clone(), 1, 31);
        let mut many = EnvBatch::with_streams(t, 3, 5);
        assert!(many.reseed(1, 31));
        many.restart(1, None);
        let starts = |b: &EnvBatch, i: usize| (b.state.x[i], b.state.z[i], b.state.psi[i]);
        assert_eq!(starts(&one, 0), starts(&many, 1));
        let e1: Vec<_> = episodes(&mut one, 400)
            .into_iter()
            .map(|e| (e.1, e.2, e.3))
            .collect();
        let mut many1 = EnvBatch::with_streams(many.task.clone(), 1, 0);
        assert!(many1.reseed(0, 31));
        many1.restart(0, None);
        let e2: Vec<_> = episodes(&mut many1, 400)
            .into_iter()
            .map(|e| (e.1, e.2, e.3))
            .collect();
        assert!(!e1.is_empty());
        assert_eq!(e1, e2);
    }

    #[test]
    fn restart_at_a_given_start_flies_from_it_and_a_list_batch_cannot_be_reseeded() {
        let t = Task::from_config(&Config::default());
        let mut b = EnvBatch::with_starts(t.clone(), 1, vec![Start::at(9e3, 0.0, 0.0)]);
        assert!(!b.reseed(0, 1));
        b.restart(0, Some(Start::at(-1500.0, 0.0, 0.0)));
        assert_eq!((b.state.x[0], b.state.steps[0]), (-1500.0, 0));
        let mut out = StepOut::default();
        for _ in 0..3 {
            b.step(&[0], &mut out);
        }
        assert_eq!(out.finished[0].outcome, Outcome::Success);
        assert_eq!(out.finished[0].steps, 3);
    }

    fn scenario_task(f: impl Fn(&mut Config)) -> Task {
        let mut c = Config::default();
        f(&mut c);
        c.validate().unwrap();
        Task::from_config(&c)
    }

    #[test]
    fn the_env_with_wind_at_zero_is_the_papers_env_bit_for_bit() {
        let plain = Task::from_config(&Config::default());
        let calm = scenario_task(|c| {
            c.scenario.wind.enabled = true;
            c.scenario.wind.speed = Some(0.0);
            c.scenario.wind.direction_deg = Some(37.0);
            c.scenario.wind.observed = false;
        });
        let (mut a, mut b) = (
            EnvBatch::with_streams(plain, 4, 3),
            EnvBatch::with_streams(calm, 4, 3),
        );
        let (mut oa, mut ob) = (StepOut::default(), StepOut::default());
        for k in 0..4000 {
            let act: Vec<usize> = (0..4).map(|i| (k / 9 + i * 2) % 5).collect();
            a.step(&act, &mut oa);
            b.step(&act, &mut ob);
            assert_eq!(a.obs, b.obs);
            assert_eq!(oa.reward, ob.reward);
            // The same ends; only the recorded (calm) wind direction differs.
            let plain: Vec<_> = ob
                .finished
                .iter()
                .map(|e| EpisodeEnd {
                    cond: Conditions::default(),
                    ..*e
                })
                .collect();
            assert_eq!(oa.finished, plain);
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.state.x), bits(&b.state.x));
        assert_eq!(bits(&a.state.z), bits(&b.state.z));
    }

    #[test]
    fn a_level_arc_in_wind_is_the_air_arc_plus_the_drift() {
        // Wind 40 m/s blowing East (ψ_W = 3π/2); 30 s of hard left from the origin
        // area, heading North: the air arc is a circle of radius v/ω, exact.
        let t = scenario_task(|c| {
            c.scenario.wind.enabled = true;
            c.scenario.wind.speed = Some(40.0);
            c.scenario.wind.direction_deg = Some(270.0);
        });
        let omega = t.maneuvers.maneuvers[2].turn_accel / t.v0;
        let (x0, z0) = (-20_000.0, 3_000.0);
        let mut b = EnvBatch::with_streams(t.clone(), 1, 1);
        b.restart(
            0,
            Some(Start {
                cond: b.state.cond[0],
                ..Start::at(x0, z0, 0.0)
            }),
        );
        let mut out = StepOut::default();
        for _ in 0..30 {
            b.step(&[2], &mut out);
        }
        let (r, phi) = (t.v0 / omega, omega * 30.0);
        // Left turn from North: centre to the West (z − r); ψ grows.
        let (xa, za) = (x0 + r * phi.sin(), z0 - r * (1.0 - phi.cos()));
        assert!((b.state.x[0] - xa).abs() < 1e-6, "{} vs {xa}", b.state.x[0]);
        assert!((b.state.z[0] - (za + 40.0 * 30.0)).abs() < 1e-6);
        assert!((b.state.psi[0] - phi).abs() < 1e-9);
        // RK4 of the same maneuver with the same drift agrees.
        let mut c = Config::default();
        c.scenario.wind.enabled = true;
        c.env.integrator = Integrator::Rk4;
        let mut rk = EnvBatch::with_streams(Task::from_config(&c), 1, 1);
        rk.restart(
            0,
            Some(Start {
                cond: b.state.cond[0],
                ..Start::at(x0, z0, 0.0)
            }),
        );
        for _ in 0..30 {
            rk.step(&[2], &mut out);
        }
        assert!((rk.state.x[0] - b.state.x[0]).abs() < 0.05);
        assert!((rk.state.z[0] - b.state.z[0]).abs() < 0.05);
    }

    #[test]
    fn approach_success_needs_the_heading_and_the_disk_with_a_wrong_heading_is_not_terminal() {
        let t = scenario_task(|c| {
            c.scenario.approach.enabled = true;
            c.scenario.approach.tolerance_deg = 30.0;
        });
        let start = |psi_f_deg: f64| Start {
            cond: Conditions {
                psi_f: psi_f_deg.to_radians(),
                ..Default::default()
            },
            ..Start::at(-1500.0, 0.0, 0.0)
        };
        // Heading North into the disk: ψ_f = 350° is 10° off (success across the wrap),
        // ψ_f = 31° is outside the tolerance: the UAV flies on through the disk.
        for (psi_f, wins) in [(350.0, true), (29.9, true), (31.0, false), (180.0, false)] {
            let mut b = EnvBatch::with_starts(t.clone(), 1, vec![start(psi_f)]);
            let mut out = StepOut::default();
            for _ in 0..3 {
                b.step(&[0], &mut out);
            }
            assert!(b.state.dist[0] <= t.d_min, "inside the disk after 3 steps");
            assert_eq!(
                out.finished.first().map(|e| e.outcome),
                wins.then_some(Outcome::Success),
                "ψ_f = {psi_f}°"
            );
        }
    }

    #[test]
    fn the_dubins_potential_telescopes_along_an_episode() {
        let t = scenario_task(|c| {
            c.scenario.approach.enabled = true;
            c.reward.potential = Potential::Dubins;
            c.reward.step_cost = 0.3;
        });
        let mut start = Start::at(-9000.0, 4000.0, 2.0);
        start.cond.psi_f = 1.0;
        let l0 = t.to_go(start.x, start.z, start.psi, &start.cond);
        let mut b = EnvBatch::with_starts(t.clone(), 1, vec![start]);
        let mut out = StepOut::default();
        let mut sum = 0.0;
        for k in 0..30 {
            b.step(&[(k / 4) % 3], &mut out);
            sum += out.reward[0] as f64;
        }
        let s = &b.state;
        let l = t.to_go(s.x[0], s.z[0], s.psi[0], &s.cond[0]);
        assert!((s.togo[0] - l).abs() < 1e-9);
        let want = (l0 - l) / t.step_scale - 30.0 * 0.3;
        assert!((sum - want).abs() < 1e-3, "{sum} vs {want}");
        // On the approach line, heading ψ_f: the potential is the distance to the aim.
        let c = Conditions {
            psi_f: 0.0,
            ..Default::default()
        };
        assert!((t.to_go(-5000.0, 0.0, 0.0, &c) - 4100.0).abs() < 1e-6);
        let mut bad = Config::default();
        bad.reward.potential = Potential::Dubins;
        assert!(bad
            .validate()
            .unwrap_err()
            .0
            .contains("scenario.approach.enabled"));
    }

    #[test]
    fn edge_training_starts_fill_the_wall_band_in_their_share() {
        let t = scenario_task(|c| {
            c.env.edge_start_fraction = 0.4;
            c.env.near_start_fraction = 0.2;
        });
        let mut rng = stream_rng(4, Domain::TrainEnvs, 0);
        let n = 20_000;
        let (mut band, mut near) = (0, 0);
        for _ in 0..n {
            let s = t.sample_training_start(&mut rng);
            assert!(s.x.hypot(s.z) > t.d_min && s.x.abs() <= t.half && s.z.abs() <= t.half);
            band += usize::from(s.x.abs().max(s.z.abs()) > t.half - 3000.0);
            near += usize::from(s.x.hypot(s.z) < 5000.0);
        }
        // The band is 1 − (22/25)² = 22.6 % of the area; near starts never fall in it.
        let uniform_band = 1.0 - (22.0f64 / 25.0).powi(2);
        let want_band = 0.4 + 0.4 * uniform_band;
        let want_near = 0.2 + 0.4 * std::f64::consts::PI * (25e6 - 1e6) / 2.5e9;
        let (band, near) = (band as f64 / n as f64, near as f64 / n as f64);
        assert!((band - want_band).abs() < 0.015, "{band} vs {want_band}");
        assert!((near - want_near).abs() < 0.015, "{near} vs {want_near}");
    }

    #[test]
    fn near_training_starts_fill_the_annulus_in_their_share_and_eval_starts_stay_uniform() {
        let t = scenario_task(|c| c.env.near_start_fraction = 0.3);
        let mut rng = stream_rng(4, Domain::TrainEnvs, 0);
        let n = 20_000;
        let near = (0..n)
            .map(|_| t.sample_training_start(&mut rng))
            .filter(|s| {
                let d = s.x.hypot(s.z);
                assert!(d > t.d_min && s.x.abs() <= t.half && s.z.abs() <= t.half);
                d < 5000.0
            })
            .count() as f64
            / n as f64;
        // 30 % near, plus the uniform draws that happen to fall within 5 km (≈ 3 %).
        let want = 0.3 + 0.7 * std::f64::consts::PI * (25e6 - 1e6) / 2.5e9;
        assert!((near - want).abs() < 0.015, "{near} vs {want}");
        let plain = Task::from_config(&Config::default());
        let (mut a, mut b) = (
            stream_rng(4, Domain::TrainEnvs, 0),
            stream_rng(4, Domain::TrainEnvs, 0),
        );
        for _ in 0..100 {
            assert_eq!(
                plain.sample_training_start(&mut a),
                plain.sample_start(&mut b)
            );
        }
        assert_eq!(
            episode_starts(&t, 9, Domain::Eval, 50),
            episode_starts(&plain, 9, Domain::Eval, 50),
            "evaluation lists ignore the training share"
        );
    }
}

#[cfg(test)]
mod mission_tests {
    use super::*;
    use crate::config::Config;
    use crate::sim::mission::{Mission, Zone};

    fn mission_task(f: impl Fn(&mut Config)) -> Task {
        let mut c = Config::default();
        f(&mut c);
        c.validate().unwrap();
        Task::from_config(&c)
    }

    /// A start 10 km South of the target heading North, with `mission`.
    fn start_with(mission: Mission) -> Start {
        let mut s = Start::at(-10_000.0, 0.0, 0.0);
        s.cond.mission = mission;
        s
    }

    /// Flies env 0 level until its episode ends: the reward of every step, the end.
    fn fly_level_to_the_end(b: &mut EnvBatch) -> (Vec<f64>, EpisodeEnd) {
        let mut out = StepOut::default();
        let mut rewards = vec![];
        while out.finished.is_empty() {
            b.step(&[0], &mut out);
            rewards.push(out.reward[0] as f64);
        }
        (rewards, out.finished[0])
    }

    #[test]
    fn a_route_is_captured_in_order_with_a_bonus_and_succeeds_at_the_last_waypoint() {
        let t = mission_task(|c| {
            c.scenario.route.enabled = true;
            c.scenario.route.waypoints = 2;
            c.scenario.route.bonus = 1.0;
        });
        assert_eq!(t.max_steps, 2000, "max_steps scales with the waypoints");
        let mut m = Mission {
            n_waypoints: 2,
            ..Mission::default()
        };
        m.waypoints[0] = [-5000.0, 0.0];
        let mut b = EnvBatch::with_starts(t.clone(), 1, vec![start_with(m)]);
        let left = t.observer.waypoints_left_at();
        assert_eq!(b.obs_raw[0], 5000.0, "D_T of the first waypoint");
        assert_eq!(b.obs_raw[left], 2.0);
        let (rewards, end) = fly_level_to_the_end(&mut b);
        // 200 m per step: inside 1 km of (−5 km, 0) after 20 steps, of the target after 45.
        assert_eq!((end.outcome, end.steps, end.leg), (Outcome::Success, 45, 1));
        let shaping = 200.0 / 200.0 - 0.8;
        assert!((rewards[18] - shaping).abs() < 1e-6);
        assert!(
            (rewards[19] - (shaping + 1.0)).abs() < 1e-6,
            "the bonus at capture"
        );
        assert!(
            (rewards[20] - shaping).abs() < 1e-6,
            "no jump in the potential"
        );
        assert_eq!(rewards[44], 1.0);
        // Flying past the first waypoint's disk without entering it captures nothing.
        let mut far = m;
        far.waypoints[0] = [-5000.0, 1100.0];
        let mut b = EnvBatch::with_starts(t, 1, vec![start_with(far)]);
        let mut out = StepOut::default();
        for _ in 0..45 {
            b.step(&[0], &mut out);
        }
        assert!(out.finished.is_empty() && b.state.leg[0] == 0);
        assert!(
            b.state.dist[0] > 1000.0,
            "the target disk does not count first"
        );
    }

    /// Rewards of flying North along z = 0 from 10 km South of the target, past a
    /// first waypoint 700 m off the line: captured after 22 steps (600 m short of it,
    /// 922 m away), the target after 45.
    fn off_line_route_rewards(potential: RoutePotential) -> Vec<f64> {
        let t = mission_task(|c| {
            c.scenario.route.enabled = true;
            c.scenario.route.waypoints = 2;
            c.scenario.route.potential = potential;
        });
        let mut m = Mission {
            n_waypoints: 2,
            ..Mission::default()
        };
        m.waypoints[0] = [-5000.0, 700.0];
        let mut b = EnvBatch::with_starts(t, 1, vec![start_with(m)]);
        let (rewards, end) = fly_level_to_the_end(&mut b);
        assert_eq!((end.outcome, end.steps, end.leg), (Outcome::Success, 45, 1));
        rewards
    }

    #[test]
    fn the_leg_potential_restarts_at_a_capture_off_the_line() {
        let rewards = off_line_route_rewards(RoutePotential::Leg);
        // The capture step pays the progress towards the captured waypoint and the
        // bonus; the next step's progress is measured to the target.
        let capture = (800f64.hypot(700.0) - 600f64.hypot(700.0)) / 200.0 - 0.8 + 1.0;
        assert!(
            (rewards[21] - capture).abs() < 1e-5,
            "{} vs {capture}",
            rewards[21]
        );
        assert!((rewards[22] - (200.0 / 200.0 - 0.8)).abs() < 1e-5);
    }

    #[test]
    fn the_route_potential_telescopes_over_the_route_through_the_centres() {
        let rewards = off_line_route_rewards(RoutePotential::Route);
        let leg = 5000f64.hypot(700.0);
        // The capture step pays the drop from (its distance before + the leg after) to
        // the distance to the target, then the bonus.
        let capture = (800f64.hypot(700.0) + leg - 5600.0) / 200.0 - 0.8 + 1.0;
        assert!(
            (rewards[21] - capture).abs() < 1e-5,
            "{} vs {capture}",
            rewards[21]
        );
        // All the progress but the terminal step's is Φ(start) − Φ(44 steps): the
        // capture's jump included, nothing lost or gained at the waypoint.
        let progress: f64 = rewards[..44].iter().map(|r| r + 0.8).sum::<f64>() - 1.0;
        let closed = (2.0 * leg - 1200.0) / 200.0;
        assert!((progress - closed).abs() < 1e-4, "{progress} vs {closed}");
    }

    #[test]
    fn a_straight_line_through_a_zone_between_two_decisions_ends_as_entered_zone() {
        let t = mission_task(|c| c.scenario.zones.enabled = true);
        let mut m = Mission {
            n_zones: 1,
            ..Mission::default()
        };
        // Both decision points around it (−9.2 km and −9 km) are 100 m from its centre.
        m.zones[0] = Zone {
            north: -9100.0,
            east: 0.0,
            radius: 50.0,
        };
        let mut b = EnvBatch::with_starts(t.clone(), 1, vec![start_with(m)]);
        let mut out = StepOut::default();
        for _ in 0..4 {
            b.step(&[0], &mut out);
        }
        assert!(out.finished.is_empty());
        assert_eq!(b.obs_raw[t.observer.zones_at()], 50.0, "edge distance");
        b.step(&[0], &mut out);
        assert_eq!(out.finished[0].outcome, Outcome::EnteredZone);
        assert!(out.terminated[0] && out.reward[0] == 0.0);
        // The same zone 60 m to the side is passed by.
        m.zones[0].east = 110.0;
        let mut b = EnvBatch::with_starts(t, 1, vec![start_with(m)]);
        let mut ends = vec![];
        while ends.is_empty() {
            b.step(&[0], &mut out);
            ends.extend(out.finished.iter().map(|e| e.outcome));
        }
        assert_eq!(ends, [Outcome::Success]);
    }

    /// The zone test on the rolling track (0.25 s substeps) against the same flight in
    /// 1 ms pieces, a command delay and wind drift included: zones whose edge lies
    /// within a metre of the dense track are skipped (the chords' bow is under 0.9 m).
    #[test]
    fn the_rolling_zone_test_agrees_with_a_dense_track() {
        use crate::seeding::{stream_rng, Domain};
        use crate::sim::roll::RollModel;
        use rand::Rng;
        let m = RollModel {
            tau: 0.12,
            max_rate: 97f64.to_radians(),
            delay: 0.0,
        };
        let hard = (1.0f64 / 3.0).acos();
        let (v, g, dt): (f64, f64, f64) = (200.0, 9.81, 1e-3);
        let mut rng = stream_rng(7, Domain::Eval, 0);
        let (mut hits, mut checked) = (0, 0);
        for _ in 0..400 {
            let bank = rng.gen_range(-hard..hard);
            let cmd = [-hard, 0.0, hard, 0.5 * hard][rng.gen_range(0..4)];
            let wind = [
                None,
                Some((rng.gen_range(-30.0..30.0), rng.gen_range(-30.0..30.0))),
            ][rng.gen_range(0..2)];
            let start = BankedPose {
                x: 0.0,
                z: 0.0,
                psi: rng.gen_range(0.0..std::f64::consts::TAU),
                bank,
            };
            let (w, t) = (wind.unwrap_or((0.0, 0.0)), rng.gen_range(0.3..3.0));
            // A delay flown under the previous command, then the command: the second
            // portion's pieces drift from `delay` s on.
            let (prev, delay) = [(bank, 0.0), (-hard, 0.27)][rng.gen_range(0..2)];
            let mut dense = vec![(0.0, 0.0)];
            let mut p = start;
            for k in 1..=((delay + t) / dt).round() as u32 {
                let s = f64::from(k) * dt;
                m.fly(
                    &mut p,
                    if s <= delay + 1e-9 { prev } else { cmd },
                    v,
                    g,
                    dt,
                    dt,
                );
                dense.push((p.x + w.0 * s, p.z + w.1 * s));
            }
            let (mut pieces, mut traced_pose) = (vec![], start);
            m.fly_traced(&mut traced_pose, prev, v, g, delay, 0.25, &mut |q| {
                pieces.push((q, 0.0))
            });
            m.fly_traced(&mut traced_pose, cmd, v, g, t, 0.25, &mut |q| {
                pieces.push((q, delay))
            });
            for _ in 0..10 {
                let on = dense[rng.gen_range(0..dense.len())];
                let zone = Zone {
                    north: on.0 + rng.gen_range(-300.0..300.0),
                    east: on.1 + rng.gen_range(-300.0..300.0),
                    radius: rng.gen_range(20.0..300.0),
                };
                let nearest = dense
                    .iter()
                    .map(|&(x, z)| zone.edge_distance(x, z))
                    .fold(f64::INFINITY, f64::min);
                if nearest.abs() < 1.0 {
                    continue;
                }
                checked += 1;
                let traced = pieces
                    .iter()
                    .any(|&(q, since)| piece_enters(&zone, q, v, since, wind));
                assert_eq!(
                    traced,
                    nearest < 0.0,
                    "{zone:?} from {start:?} to {cmd} for {t} s"
                );
                hits += usize::from(traced);
            }
        }
        assert!(hits > 500 && checked - hits > 500, "{hits} of {checked}");
    }

    /// With roll dynamics the zone test follows the rolling track: the first decision
    /// keeps a hard right bank through the delay and then rolls out, so the track bows
    /// off the straight line between the decision's ends (1.6 m). A 1 m zone on the track half
    /// a second in is entered; the same zone mirrored across that line is not.
    #[test]
    fn a_rolling_track_through_a_zone_ends_as_entered_zone() {
        let t = mission_task(|c| {
            c.scenario.zones.enabled = true;
            c.scenario.roll.enabled = true;
        });
        let hard = (1.0f64 / 3.0).acos();
        let first_decision = |(north, east): (f64, f64)| {
            let mut m = Mission {
                n_zones: 1,
                ..Mission::default()
            };
            m.zones[0] = Zone {
                north,
                east,
                radius: 1.0,
            };
            let mut start = start_with(m);
            (start.cond.roll_tau, start.cond.roll_rate) = (0.12, 97f64.to_radians());
            start.cond.roll_delay = 0.27;
            let mut b = EnvBatch::with_starts(t.clone(), 1, vec![start]);
            (b.state.bank[0], b.state.bank_cmd[0]) = (hard, hard);
            let mut out = StepOut::default();
            b.step(&[0], &mut out);
            let end = (b.state.x[0], b.state.z[0]);
            (out.finished.first().map(|e| e.outcome), end)
        };
        let start = (-10_000.0, 0.0);
        let (none, end) = first_decision((0.0, 1e6));
        assert_eq!(none, None);
        let mut on = BankedPose {
            x: start.0,
            z: start.1,
            psi: 0.0,
            bank: hard,
        };
        let model = crate::sim::roll::RollModel {
            tau: 0.12,
            max_rate: 97f64.to_radians(),
            delay: 0.27,
        };
        model.fly(&mut on, hard, 200.0, t.g, 0.27, 0.25);
        model.fly(&mut on, 0.0, 200.0, t.g, 0.23, 0.25);
        let off = crate::sim::mission::segment_distance((on.x, on.z), start, end);
        assert!(off > 1.5, "the track bows {off} m from the line");
        assert_eq!(first_decision((on.x, on.z)).0, Some(Outcome::EnteredZone));
        // Mirrored across the line start -> end.
        let (ux, uz) = ((end.0 - start.0), (end.1 - start.1));
        let along = ((on.x - start.0) * ux + (on.z - start.1) * uz) / (ux * ux + uz * uz);
        let foot = (start.0 + along * ux, start.1 + along * uz);
        let mirrored = (2.0 * foot.0 - on.x, 2.0 * foot.1 - on.z);
        assert_eq!(first_decision(mirrored).0, None);
    }

    /// Length of the shortest path around one circle of radius r between two points
    /// a and b from its centre, θ apart as seen from it (two tangents and the arc
    /// between their points).
    fn around_one_circle(a: f64, b: f64, theta: f64, r: f64) -> f64 {
        let arc = theta - (r / a).acos() - (r / b).acos();
        (a * a - r * r).sqrt() + (b * b - r * r).sqrt() + r * arc
    }

    #[test]
    fn the_around_potential_is_the_way_round_a_zone_on_the_line() {
        let around = mission_task(|c| {
            c.scenario.zones.enabled = true;
            c.scenario.zones.potential = crate::config::ZonePotential::Around;
        });
        let mut m = Mission {
            n_zones: 1,
            ..Mission::default()
        };
        m.zones[0] = Zone {
            north: -5000.0,
            east: 0.0,
            radius: 2000.0,
        };
        let mut b = EnvBatch::with_starts(around.clone(), 1, vec![start_with(m)]);
        let phi0 = around_one_circle(5000.0, 5000.0, std::f64::consts::PI, 2000.0);
        assert!(
            (b.state.togo[0] - phi0).abs() < 1e-6,
            "{} vs {phi0}",
            b.state.togo[0]
        );
        let mut out = StepOut::default();
        b.step(&[0], &mut out);
        let phi1 = around_one_circle(4800.0, 5000.0, std::f64::consts::PI, 2000.0);
        assert!((b.state.togo[0] - phi1).abs() < 1e-6);
        let paid = around.shaping_reward(phi0, phi1);
        assert!((out.reward[0] as f64 - paid).abs() < 1e-5);
        // Flying at the centre earns the cosine of the half-angle: √(a² − r²)/a of 200 m.
        let cos_half = (4800f64.powi(2) - 2000f64.powi(2)).sqrt() / 4800.0;
        assert!(
            (phi0 - phi1 - 200.0 * cos_half).abs() < 5.0,
            "{}",
            phi0 - phi1
        );
        // The straight potential pays the full 200 m for the same step.
        let straight = mission_task(|c| c.scenario.zones.enabled = true);
        let mut b = EnvBatch::with_starts(straight.clone(), 1, vec![start_with(m)]);
        b.step(&[0], &mut out);
        assert!((out.reward[0] as f64 - straight.shaping_reward(10_000.0, 9_800.0)).abs() < 1e-5);
        // A zone off the line leaves the around potential the straight distance.
        m.zones[0].east = 2500.0;
        let b = EnvBatch::with_starts(around, 1, vec![start_with(m)]);
        assert_eq!(b.state.togo[0], 10_000.0);
    }

    #[test]
    fn the_planner_potential_pays_the_turn_to_the_shorter_side_of_a_zone() {
        use crate::config::ZonePotential;
        let planner = mission_task(|c| {
            c.scenario.zones.enabled = true;
            c.scenario.zones.potential = ZonePotential::Planner;
        });
        let mut m = Mission {
            n_zones: 1,
            ..Mission::default()
        };
        // Far off the line: facing the target, the way into its disk is straight.
        m.zones[0] = Zone {
            north: -5000.0,
            east: 8000.0,
            radius: 2000.0,
        };
        let b = EnvBatch::with_starts(planner.clone(), 1, vec![start_with(m)]);
        let straight = 10_000.0 - planner.goal_radius;
        assert!(
            (b.state.togo[0] - straight).abs() < 1e-6,
            "{}",
            b.state.togo[0]
        );
        // 500 m East of the line (ψ > 0 heads West): heading West, the shorter way
        // round, is worth more than heading East, and the mirror image the other way.
        for (east, west_is_shorter) in [(500.0, true), (-500.0, false)] {
            m.zones[0].east = east;
            let b = EnvBatch::with_starts(planner.clone(), 1, vec![start_with(m)]);
            let cond = b.state.cond[0];
            let phi = |psi: f64| planner.mission_to_go((-10_000.0, 0.0, psi), 0.0, &cond, 0);
            assert_eq!(phi(0.2) < phi(-0.2), west_is_shorter, "zone at {east} m");
            // Never shorter than the heading-blind way round the bare zone.
            let bare = cond
                .mission
                .around_zones((-10_000.0, 0.0), (0.0, 0.0))
                .unwrap();
            assert!(
                phi(0.0) > bare - planner.goal_radius + 100.0,
                "{} vs {bare}",
                phi(0.0)
            );
        }
        // The batch pays each step the change of this heading-aware potential (ten
        // decisions, short of the zone).
        let mut b = EnvBatch::with_starts(planner.clone(), 1, vec![start_with(m)]);
        let mut out = StepOut::default();
        let mut prev = b.state.togo[0];
        for k in 0..10 {
            b.step(&[[1, 2, 0][k % 3]], &mut out);
            let s = &b.state;
            let now = planner.mission_to_go((s.x[0], s.z[0], s.psi[0]), s.dist[0], &s.cond[0], 0);
            assert!((s.togo[0] - now).abs() < 1e-9);
            let paid = planner.shaping_reward(prev, now);
            assert!((out.reward[0] as f64 - paid).abs() < 1e-5, "step {k}");
            prev = now;
        }
    }

    #[test]
    fn mission_observations_name_every_field_and_encode_to_their_width() {
        let t = mission_task(|c| {
            c.scenario.route.enabled = true;
            c.scenario.zones.enabled = true;
            c.scenario.zones.count = 2;
            c.scenario.zones.observed = 3;
            c.observation.encoding = crate::config::Encoding::Area;
        });
        let o = &t.observer;
        assert_eq!(o.raw_fields().len(), o.raw_dim());
        assert_eq!(o.raw_dim(), 5 + 3 + 9);
        assert_eq!(o.dim(), 5 + 4 + 12);
        let b = EnvBatch::with_streams(t.clone(), 2, 7);
        let raw = b.observations();
        let row = raw.raw_row(0);
        let s = &b.state;
        let m = &s.cond[0].mission;
        let (wx, wz) = m.waypoint(1);
        let at = o.lookahead_at();
        assert!((row[at] as f64 - (s.x[0] - wx).hypot(s.z[0] - wz)).abs() < 0.01);
        assert_eq!(row[o.waypoints_left_at()], 3.0);
        let z = o.zones_at();
        let edges = [row[z] as f64, row[z + 3] as f64];
        assert!(edges[0] <= edges[1], "nearest first");
        assert_eq!((row[z + 6], row[z + 8]), (o.d_max as f32, 0.0), "padding");
        assert_eq!(o.raw_ranges().len(), o.raw_dim());
    }

    #[test]
    fn drawn_missions_keep_the_paper_stream_when_off() {
        let plain = Task::from_config(&Config::default());
        let starts = episode_starts_for(&plain);
        assert!(starts.iter().all(|s| s.cond.mission.is_empty()));
        let json = serde_json::to_string(&starts[0]).unwrap();
        assert!(!json.contains("mission"), "{json}");
        let route = mission_task(|c| c.scenario.route.enabled = true);
        let s = episode_starts_for(&route);
        let back: Start = serde_json::from_str(&serde_json::to_string(&s[0]).unwrap()).unwrap();
        assert_eq!(back, s[0], "a mission start survives its JSON");
    }

    fn episode_starts_for(t: &Task) -> Vec<Start> {
        crate::sim::task::episode_starts(t, 3, crate::seeding::Domain::Eval, 20)
    }
}
