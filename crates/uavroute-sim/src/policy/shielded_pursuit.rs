//! The `shielded_pursuit` baseline (roll dynamics): pursuit behind the rolling wall
//! shield (`sim::rolling_walls`). Of the maneuvers after which a hard turn, rolled
//! into, still circles inside the walls it flies the one pursuit would (the step turn
//! nearest to the bearing); where none does (the slowest aircraft of the ranges could
//! not turn away there, a faster one may), pursuit's own choice. It is the strongest
//! rule-based policy this project has for an aircraft that rolls: what a learned policy
//! behind the same shield must beat to show that it learned more than the shield.

use crate::config::ConfigError;
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::observation::{bearing, Observations};
use crate::sim::roll::BankedPose;
use crate::sim::rolling_walls::RollingWallLookahead;
use crate::sim::task::Task;

/// Pursuit behind the rolling wall shield.
pub struct ShieldedPursuitPolicy {
    pursuit: PursuitPolicy,
    walls: RollingWallLookahead,
    /// Raw column of the bank (the roll rate follows).
    bank_at: usize,
    /// Each env's command in flight: the bank of its previous decision (level at a
    /// start, where the aircraft is trimmed wings level).
    command: Vec<f64>,
    margins: Vec<f64>,
}

impl ShieldedPursuitPolicy {
    /// The baseline of `task`: roll dynamics (whose raw fields carry the bank and the
    /// roll rate), a single target and a level library.
    pub fn new(task: &Task) -> Result<ShieldedPursuitPolicy, ConfigError> {
        let single = task.scenario.route.is_none();
        let walls = RollingWallLookahead::of(task).filter(|_| single).ok_or_else(|| {
            ConfigError(
                "shielded_pursuit needs roll dynamics (scenario.roll.enabled: true), a single target and level maneuvers (e.g. --config configs/f16.yaml)".into(),
            )
        })?;
        Ok(ShieldedPursuitPolicy {
            pursuit: PursuitPolicy::new(task),
            margins: vec![0.0; walls.banks().len()],
            walls,
            bank_at: task.observer.bank_at(),
            command: Vec::new(),
        })
    }

    /// The action for raw row `o` with `command` in flight.
    fn act_one(&mut self, o: &[f32], command: f64) -> usize {
        let (d, psi_t, psi) = (f64::from(o[0]), f64::from(o[1]), f64::from(o[2]));
        // The target is the origin and ψ_T the azimuth UAV → target, (cos ψ, −sin ψ).
        let pose = BankedPose {
            x: -d * psi_t.cos(),
            z: d * psi_t.sin(),
            psi,
            bank: f64::from(o[self.bank_at]),
        };
        self.walls.margins(pose, command, &mut self.margins);
        let m = &self.margins;
        let any = m.iter().any(|&v| v >= 0.0);
        self.pursuit
            .action_among(bearing(psi_t, psi), |a| !any || m[a] >= 0.0)
    }
}

impl Policy for ShieldedPursuitPolicy {
    fn begin_episode(&mut self, env: usize) {
        if let Some(c) = self.command.get_mut(env) {
            *c = 0.0;
        }
    }

    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.command.resize(obs.n, 0.0);
        for (i, a) in actions.iter_mut().enumerate() {
            *a = self.act_one(obs.raw_row(i), self.command[i]);
            self.command[i] = self.walls.banks()[*a];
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

    fn f16() -> Task {
        let mut c = Config::default();
        c.scenario.roll.enabled = true;
        c.scenario.roll.tau_s = [0.09, 0.16];
        c.scenario.roll.max_rate_deg_s = [85.0, 110.0];
        c.scenario.roll.delay_s = [0.20, 0.34];
        c.observation.encoding = crate::config::Encoding::Area;
        Task::from_config(&c)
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
}
