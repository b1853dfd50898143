//! The `shielded_pursuit` baseline (roll dynamics): pursuit behind the rolling safety
//! filter (`crate::filter`, `walls: rolling`, no prior, no keep rule).
//!
//! Pursuit scores each maneuver by how near its one-decision turn is to the bearing,
//! so the filter flies the allowed step turn nearest to the bearing. It is the
//! strongest rule-based policy this project has for an aircraft that rolls: what a
//! learned policy behind the same filter must beat to show that it learned more than
//! the filter.

use crate::config::{ConfigError, WallTest};
use crate::filter::{Filtered, SafetyFilter, Scorer};
use crate::policy::PursuitPolicy;
use crate::sim::observation::Observations;
use crate::sim::task::Task;

/// Pursuit behind the rolling wall filter of `task`.
pub fn shielded_pursuit(task: &Task) -> Result<Filtered, ConfigError> {
    let filter = SafetyFilter::new(task, WallTest::Rolling, 0.0, false)
        .map_err(|e| ConfigError(format!("shielded_pursuit: {}", e.0)))?;
    let n = task.maneuvers.len();
    Ok(Filtered::new(
        Box::new(PursuitPolicy::new(task)),
        Some(filter),
        n,
        "shielded_pursuit".into(),
    ))
}

impl Scorer for PursuitPolicy {
    /// Minus each maneuver's miss of the bearing: the best score is pursuit's choice,
    /// and among allowed ones the nearest step turn (the first on a tie).
    fn scores(&mut self, obs: &Observations, out: &mut [f64]) -> anyhow::Result<()> {
        let k = out.len() / obs.n.max(1);
        for i in 0..obs.n {
            let o = obs.raw_row(i);
            self.scores_for(
                crate::sim::observation::bearing(f64::from(o[1]), f64::from(o[2])),
                &mut out[i * k..(i + 1) * k],
            );
        }
        Ok(())
    }

    fn name(&self) -> String {
        crate::policy::Policy::name(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::evaluate::rollout::run;
    use crate::sim::roll::BankedPose;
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
        let e = shielded_pursuit(&Task::from_config(&Config::default()))
            .err()
            .unwrap();
        assert!(e.0.contains("scenario.roll.enabled"), "{e}");
        let mut c = Config::default();
        c.scenario.roll.enabled = true;
        c.scenario.roll.observed = false;
        assert!(shielded_pursuit(&Task::from_config(&c)).is_ok());
        assert!(shielded_pursuit(&f16()).is_ok());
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
            let e = shielded_pursuit(&Task::from_config(&d)).err().unwrap();
            assert!(e.0.contains("calm air"), "{e}");
        }
        // Blind to zones: flown only when asked for, never listed as the bar there.
        let mut z = c.clone();
        z.scenario.zones.enabled = true;
        let zones = Task::from_config(&z);
        assert!(shielded_pursuit(&zones).is_ok());
        let listed = crate::policy::applicable_baselines(&zones);
        assert!(!listed.contains(&"shielded_pursuit"), "{listed:?}");
        assert_eq!(listed[0], "zone_gap_pursuit");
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
        let shield = SafetyFilter::new(&t, WallTest::Rolling, 0.0, false).unwrap();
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
        let full = SafetyFilter::new(&f16(), WallTest::Rolling, 0.0, false).unwrap();
        let centre = SafetyFilter::new(&centre_only(), WallTest::Rolling, 0.0, false).unwrap();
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
