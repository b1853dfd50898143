//! The `shielded_pursuit` baseline (roll dynamics): pursuit behind the rolling wall
//! shield (`sim::rolling_walls`), and the shield's rule itself ([`RollingShield`]).
//!
//! A maneuver is allowed when after it a hard turn, rolled into, still circles inside
//! the walls (its margin ≥ 0), and pursuit's own choice also when pursuit flown on from
//! it captures the target without leaving the area: the margins ask for a circle that
//! can be flown for ever, and near a wall that pursuit clears on its way in they forbid
//! turns that win, at a cost of a decision or two (0.001–0.004 decisions a win in
//! JSBSim, docs/jsbsim.md). Both flights are the slowest aircraft's the configured
//! ranges allow, so from a state where some maneuver is allowed the one taken leaves a
//! state where one is, for that aircraft. Where none is (the slowest aircraft could
//! not get out there, a faster one may), every one is. Of the allowed ones the
//! baseline flies the one pursuit would (the step turn nearest to the bearing). It is
//! the strongest rule-based policy this project has for an aircraft that rolls: what a
//! learned policy behind the same shield must beat to show that it learned more than
//! the shield.

use crate::config::ConfigError;
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::observation::{bearing, Observations};
use crate::sim::roll::BankedPose;
use crate::sim::rolling_walls::RollingWallLookahead;
use crate::sim::task::Task;

/// The rolling wall shield as a policy of raw rows flies it: the lookahead, pursuit's
/// rule, the raw column of the bank, and each env's command in flight, which it keeps
/// itself (the bank of its previous decision; level at a start, where the aircraft is
/// trimmed wings level).
pub struct RollingShield {
    walls: RollingWallLookahead,
    /// The lookahead flown by the aircraft at the centre of the ranges (configs/f16.yaml's
    /// is within 0.003 s and 0.6 °/s of the JSBSim F-16's fit): the keep rule's
    /// continuation ([`Self::centre_pursuit_capture`]).
    centre: RollingWallLookahead,
    pursuit: PursuitPolicy,
    /// Raw column of the bank (the roll rate follows).
    bank_at: usize,
    command: Vec<f64>,
    margins: Vec<f64>,
    allowed: Vec<bool>,
    d_min: f64,
    /// Decisions a pursuit continuation flies before it counts as lost: the episode's
    /// limit (a raw row does not carry the decisions already flown).
    horizon: u32,
}

impl RollingShield {
    /// The shield of `task` for `name` (a baseline, in errors): roll dynamics (whose
    /// raw fields carry the bank and the roll rate), a single target reached by its
    /// capture disk alone (no approach heading), calm air and a level library.
    pub fn new(task: &Task, name: &str) -> Result<RollingShield, ConfigError> {
        let sc = &task.scenario;
        let plain = sc.route.is_none() && sc.approach.is_none() && sc.wind.is_none();
        let walls = RollingWallLookahead::of(task).filter(|_| plain).ok_or_else(|| {
            ConfigError(format!(
                "{name} needs roll dynamics (scenario.roll.enabled: true), a single target without an approach heading, calm air and level maneuvers (configs/f16.yaml's task)"
            ))
        })?;
        let n = walls.banks().len();
        Ok(RollingShield {
            centre: walls.at_centre(),
            margins: vec![0.0; n],
            allowed: vec![false; n],
            walls,
            pursuit: PursuitPolicy::new(task),
            bank_at: task.observer.bank_at(),
            command: Vec::new(),
            d_min: task.d_min,
            horizon: task.max_steps,
        })
    }

    /// Decisions to capture when maneuver `first` is flown from `pose` (the target at
    /// the origin) with the bank `pending` in flight, and pursuit after it, by the
    /// slowest aircraft of the ranges; `None` when the flight leaves the area (at a
    /// decision's end, as the episode does) or flies [`Self::horizon`] decisions.
    pub fn pursuit_capture(&self, pose: BankedPose, pending: f64, first: usize) -> Option<u32> {
        self.capture_by(&self.walls, pose, pending, first)
    }

    /// [`Self::pursuit_capture`] flown by the aircraft at the centre of the ranges: the
    /// keep rule of the exported shield (`scripts/ensemble.py --keep-winning-pursuit`)
    /// lets a critic override pursuit only where this flight does not capture. The
    /// centre is the nominal aircraft (configs/f16.yaml's ranges are centred near the
    /// JSBSim F-16's fit), so there pursuit's course is predicted to win already.
    pub fn centre_pursuit_capture(
        &self,
        pose: BankedPose,
        pending: f64,
        first: usize,
    ) -> Option<u32> {
        self.capture_by(&self.centre, pose, pending, first)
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

    /// Env `env` starts wings level.
    pub fn begin_episode(&mut self, env: usize) {
        if let Some(c) = self.command.get_mut(env) {
            *c = 0.0;
        }
    }

    /// Which maneuvers are allowed for a UAV at `pose` with `pending` in flight and
    /// bearing `dpsi` (see the module's doc), one per maneuver.
    pub fn allowed(&mut self, pose: BankedPose, pending: f64, dpsi: f64) -> &[bool] {
        self.walls.margins(pose, pending, &mut self.margins);
        for (ok, &m) in self.allowed.iter_mut().zip(&self.margins) {
            *ok = m >= 0.0;
        }
        let own = self.pursuit.action_for(dpsi);
        if !self.allowed[own] && self.pursuit_capture(pose, pending, own).is_some() {
            self.allowed[own] = true;
        }
        if !self.allowed.contains(&true) {
            self.allowed.fill(true);
        }
        &self.allowed
    }

    /// Pursuit's choice among the allowed maneuvers for raw row `o` of env `env`, whose
    /// bank becomes that env's command in flight.
    pub fn act_one(&mut self, env: usize, o: &[f32]) -> usize {
        if self.command.len() <= env {
            self.command.resize(env + 1, 0.0);
        }
        let (d, psi_t, psi) = (f64::from(o[0]), f64::from(o[1]), f64::from(o[2]));
        // The target is the origin and ψ_T the azimuth UAV → target, (cos ψ, −sin ψ).
        let pose = BankedPose {
            x: -d * psi_t.cos(),
            z: d * psi_t.sin(),
            psi,
            bank: f64::from(o[self.bank_at]),
        };
        let dpsi = bearing(psi_t, psi);
        self.allowed(pose, self.command[env], dpsi);
        let a = self.pursuit.action_among(dpsi, |a| self.allowed[a]);
        self.command[env] = self.walls.banks()[a];
        a
    }
}

/// Pursuit behind the rolling wall shield.
pub struct ShieldedPursuitPolicy {
    shield: RollingShield,
}

impl ShieldedPursuitPolicy {
    /// The baseline of `task` (what [`RollingShield::new`] needs).
    pub fn new(task: &Task) -> Result<ShieldedPursuitPolicy, ConfigError> {
        Ok(ShieldedPursuitPolicy {
            shield: RollingShield::new(task, "shielded_pursuit")?,
        })
    }
}

impl Policy for ShieldedPursuitPolicy {
    fn begin_episode(&mut self, env: usize) {
        self.shield.begin_episode(env);
    }

    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for (i, a) in actions.iter_mut().enumerate() {
            *a = self.shield.act_one(i, obs.raw_row(i));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "shielded_pursuit".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::evaluate::rollout::run;
    use crate::sim::task::{Outcome, Start};

    /// configs/f16.yaml's task with the roll ranges `tau` (s), `rate` (°/s), `delay` (s).
    fn roll_task(tau: [f64; 2], rate: [f64; 2], delay: [f64; 2]) -> Task {
        let mut c = Config::default();
        c.scenario.roll.enabled = true;
        c.scenario.roll.tau_s = tau;
        c.scenario.roll.max_rate_deg_s = rate;
        c.scenario.roll.delay_s = delay;
        c.observation.encoding = crate::config::Encoding::Area;
        Task::from_config(&c)
    }

    fn f16() -> Task {
        roll_task([0.09, 0.16], [85.0, 110.0], [0.20, 0.34])
    }

    #[test]
    fn it_needs_roll_dynamics() {
        let e = ShieldedPursuitPolicy::new(&Task::from_config(&Config::default()))
            .err()
            .unwrap();
        assert!(e.0.contains("scenario.roll.enabled"), "{e}");
        let mut c = Config::default();
        c.scenario.roll.enabled = true;
        c.scenario.roll.observed = false;
        assert!(ShieldedPursuitPolicy::new(&Task::from_config(&c)).is_ok());
        assert!(ShieldedPursuitPolicy::new(&f16()).is_ok());
        // The continuation flies calm air to the capture disk alone.
        for (wind, approach, route) in [
            (true, false, false),
            (false, true, false),
            (false, false, true),
        ] {
            let mut d = c.clone();
            d.scenario.wind.enabled = wind;
            d.scenario.approach.enabled = approach;
            d.scenario.route.enabled = route;
            let e = ShieldedPursuitPolicy::new(&Task::from_config(&d))
                .err()
                .unwrap();
            assert!(e.0.contains("calm air"), "{e}");
        }
    }

    /// Four wall starts of evaluation seed 1 that pursuit loses to the roll-in
    /// (docs/jsbsim.md; as starts made by hand they fly the centre of the ranges, a
    /// faster aircraft than the shield's): the shielded pursuit wins them; far from the
    /// walls the two fly the same. (The fifth, episode 521, a corner start, it wins
    /// with the slowest aircraft of the ranges, the one its margins are flown for, and
    /// loses with the centre one, which rolls faster into the turns it commands: the
    /// margins bound the slowest aircraft's flight, not every faster one's.)
    #[test]
    fn it_wins_wall_starts_pursuit_loses_and_is_pursuit_elsewhere() {
        let t = f16();
        let run = |name: &str, starts: &[Start]| {
            let mut p = crate::policy::baseline(name, &t, 0).unwrap().unwrap();
            run(&t, p.as_mut(), starts.to_vec(), 8, &[]).unwrap().ends
        };
        let wall = [
            Start::at(19167.9, -23809.8, 1.047),
            Start::at(-23009.2, 16689.2, 3.543),
            Start::at(-23225.2, -10264.0, 2.926),
            Start::at(-13114.9, -23430.3, 1.787),
        ];
        for (a, b) in run("pursuit", &wall)
            .iter()
            .zip(&run("shielded_pursuit", &wall))
        {
            assert_eq!(
                a.outcome,
                Outcome::LeftArea,
                "pursuit loses {:?}",
                wall[a.episode]
            );
            assert_eq!(
                b.outcome,
                Outcome::Success,
                "the shielded one wins {:?}",
                wall[b.episode]
            );
        }
        let open = [
            Start::at(8000.0, -3000.0, 2.0),
            Start::at(-12000.0, 9000.0, 0.5),
        ];
        let (p, s) = (run("pursuit", &open), run("shielded_pursuit", &open));
        for (a, b) in p.iter().zip(&s) {
            assert_eq!(
                (a.outcome, a.steps),
                (b.outcome, b.steps),
                "nothing forbidden in the open"
            );
        }
    }

    /// configs/f16.yaml's slowest aircraft as the only one: the continuation's model
    /// is then the aircraft flown.
    fn slowest_only() -> Task {
        roll_task([0.16; 2], [85.0; 2], [0.34; 2])
    }

    #[test]
    fn the_continuation_counts_decisions_to_the_capture_disk() {
        let t = slowest_only();
        let shield = RollingShield::new(&t, "test").unwrap();
        // Straight at the target, wings level: a straight line at v0.
        let pose = BankedPose {
            x: -10_100.0,
            z: 0.0,
            psi: 0.0,
            bank: 0.0,
        };
        // 10.1 km: the capture falls inside a decision, away from the disk's edge.
        let k = ((10_100.0 - t.d_min) / (t.v0 * t.dt)).ceil() as u32;
        assert_eq!(shield.pursuit_capture(pose, 0.0, 0), Some(k));
        // 100 m from the North wall, heading North: out before any turn bites.
        let wall = BankedPose {
            x: t.half - 100.0,
            z: 0.0,
            psi: 0.0,
            bank: 0.0,
        };
        assert_eq!(shield.pursuit_capture(wall, 0.0, 0), None);
    }

    /// configs/f16.yaml's roll ranges shrunk to their centre.
    fn centre_only() -> Task {
        roll_task([0.125; 2], [97.5; 2], [0.27; 2])
    }

    /// The keep rule's continuation is the centre aircraft's: the one a task whose
    /// ranges are that aircraft alone flies as its (slowest) continuation, and not
    /// the slowest aircraft's of the full ranges everywhere.
    #[test]
    fn the_centre_continuation_flies_the_aircraft_at_the_centre_of_the_ranges() {
        use rand::{Rng, SeedableRng};
        let full = RollingShield::new(&f16(), "test").unwrap();
        let centre = RollingShield::new(&centre_only(), "test").unwrap();
        let half = f16().half;
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut differ = 0;
        for _ in 0..300 {
            let pose = BankedPose {
                x: rng.gen_range(-1.0..1.0) * half,
                z: half - rng.gen_range(0.0..3000.0),
                psi: rng.gen_range(0.0..std::f64::consts::TAU),
                bank: 0.0,
            };
            let first = rng.gen_range(0..5);
            let got = full.centre_pursuit_capture(pose, 0.0, first);
            assert_eq!(got, centre.pursuit_capture(pose, 0.0, first), "{pose:?}");
            differ += usize::from(got != full.pursuit_capture(pose, 0.0, first));
        }
        assert!(
            differ > 0,
            "the slowest aircraft's flight differs somewhere"
        );
    }

    /// Where the continuation's aircraft is the one flown, the shield never stands in
    /// pursuit's way on an episode pursuit wins: its choice there always has a winning
    /// continuation, so the two fly the same decisions; and it wins starts pursuit loses.
    #[test]
    fn with_the_slowest_aircraft_it_flies_every_episode_pursuit_wins_as_pursuit() {
        use rand::{Rng, SeedableRng};
        let t = slowest_only();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let starts: Vec<Start> = (0..300)
            .map(|_| {
                let along = rng.gen_range(-0.95..0.95) * t.half;
                let across = (t.half - rng.gen_range(0.0..4000.0))
                    * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
                let (n, e) = if rng.gen_bool(0.5) {
                    (along, across)
                } else {
                    (across, along)
                };
                Start::at(n, e, rng.gen_range(0.0..std::f64::consts::TAU))
            })
            .collect();
        let run = |name: &str| {
            let mut p = crate::policy::baseline(name, &t, 0).unwrap().unwrap();
            run(&t, p.as_mut(), starts.clone(), 16, &[]).unwrap().ends
        };
        let (p, s) = (run("pursuit"), run("shielded_pursuit"));
        let (mut won, mut rescued) = (0, 0);
        for (a, b) in p.iter().zip(&s) {
            assert_eq!(a.episode, b.episode);
            if a.outcome == Outcome::Success {
                won += 1;
                assert_eq!(
                    (b.outcome, b.steps),
                    (a.outcome, a.steps),
                    "{:?}",
                    starts[a.episode]
                );
            } else if b.outcome == Outcome::Success {
                rescued += 1;
            }
        }
        assert!(won > 200, "{won} wall starts won by pursuit");
        assert!(rescued > 0, "none of pursuit's losses won");
    }
}
