//! The policy interface shared by the learned critic and the baselines (SPEC §9).

use crate::config::ConfigError;
use crate::seeding::{stream_rng, Domain};
use crate::sim::dubins::{shortest, Path, Pose};
use crate::sim::env::Task;
use crate::sim::observation::{bearing, Observations};
use crate::sim::scenario::Approach;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Picks one action per env of a batch from its current observations.
pub trait Policy {
    /// Writes `actions[i]` for every env i (idle envs may get any action).
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()>;
    /// Name for reports.
    fn name(&self) -> String;
}

/// Uniformly random maneuvers from a seeded stream.
pub struct RandomPolicy {
    rng: ChaCha8Rng,
    n_actions: usize,
}

impl RandomPolicy {
    pub fn new(n_actions: usize, seed: u64) -> RandomPolicy {
        RandomPolicy {
            rng: stream_rng(seed, Domain::Baseline, 0),
            n_actions,
        }
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, _obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for a in actions.iter_mut() {
            *a = self.rng.gen_range(0..self.n_actions);
        }
        Ok(())
    }

    fn name(&self) -> String {
        "random".into()
    }
}

/// Geometric pursuit: the maneuver whose one-step heading change best matches the
/// bearing to the target. With the default library this turns hard while
/// |Δψ| exceeds ¾ of a hard step, slightly down to ¼ of one, and flies level inside.
pub struct PursuitPolicy {
    /// Heading change of each maneuver over one decision at v0, rad.
    step_turn: Vec<f64>,
}

impl PursuitPolicy {
    pub fn new(task: &Task) -> PursuitPolicy {
        let step_turn = task
            .maneuvers
            .maneuvers
            .iter()
            .map(|m| m.turn_accel / task.v0 * task.dt)
            .collect();
        PursuitPolicy { step_turn }
    }

    /// Action for bearing Δψ (rad, > 0 = target to the left).
    pub fn action_for(&self, dpsi: f64) -> usize {
        let mut best = 0;
        for (a, &turn) in self.step_turn.iter().enumerate() {
            if (dpsi - turn).abs() < (dpsi - self.step_turn[best]).abs() {
                best = a;
            }
        }
        best
    }
}

impl Policy for PursuitPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            *a = self.action_for(bearing(o[1] as f64, o[2] as f64));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "pursuit".into()
    }
}

/// Wind-corrected pursuit (SPEC §10.2): points the ground track, not the nose, at the
/// target. The air heading that cancels the wind's cross-track part `W·sin(ψ_W − ψ_T)`
/// is `ψ_a = ψ_T − asin(W·sin(ψ_W − ψ_T) / v)` (the crab angle); it then turns like
/// [`PursuitPolicy`] towards ψ_a. Reads the wind from the raw fields, which carry it
/// whether or not the critic observes it.
pub struct WindPursuitPolicy {
    pursuit: PursuitPolicy,
    v: f64,
    /// Index of the wind speed in the raw fields (direction follows).
    wind_at: usize,
}

impl WindPursuitPolicy {
    /// Fails for a task without wind (the raw fields hold none).
    pub fn new(task: &Task) -> Result<WindPursuitPolicy, ConfigError> {
        if task.scenario.wind.is_none() {
            return Err(ConfigError(
                "wind_pursuit needs a task with wind: set scenario.wind.enabled=true (e.g. --config configs/wind.yaml)".into(),
            ));
        }
        Ok(WindPursuitPolicy {
            pursuit: PursuitPolicy::new(task),
            v: task.v0,
            wind_at: task.observer.wind_at(),
        })
    }

    /// Air heading whose ground track points at azimuth ψ_T in wind (W, ψ_W).
    pub fn crab_heading(&self, psi_t: f64, w: f64, psi_w: f64) -> f64 {
        let cross = (w * (psi_w - psi_t).sin() / self.v).clamp(-1.0, 1.0);
        psi_t - cross.asin()
    }
}

impl Policy for WindPursuitPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            let (w, psi_w) = (o[self.wind_at] as f64, o[self.wind_at + 1] as f64);
            let psi_a = self.crab_heading(o[1] as f64, w, psi_w);
            *a = self.pursuit.action_for(bearing(psi_a, o[2] as f64));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "wind_pursuit".into()
    }
}

/// The Dubins follower of the approach scenario (SPEC §10.1): at reset it plans the
/// shortest Dubins path (hard-turn radius) to the approach line's aim point
/// ([`Approach::aim`]: 0.9·D_min before the target, heading ψ_f) and tracks it with the
/// discrete maneuvers: each decision it turns like [`PursuitPolicy`] towards the plan's
/// heading one decision ahead. Whole-decision
/// switching (and any wind) makes the UAV drift off the plan; when it is more than
/// [`DubinsPolicy::REPLAN_M`] from where the plan says, it replans from where it is.
pub struct DubinsPolicy {
    pursuit: PursuitPolicy,
    radius: f64,
    /// Ground covered per decision, m.
    step: f64,
    d_min: f64,
    psi_f_at: usize,
    /// Per env: the plan and the decision it was made at.
    plans: Vec<Option<(Path, u32)>>,
}

impl DubinsPolicy {
    /// Drift from the plan that triggers a new plan, m.
    pub const REPLAN_M: f64 = 100.0;

    /// Fails for a task without the approach scenario (no ψ_f to plan to).
    pub fn new(task: &Task) -> Result<DubinsPolicy, ConfigError> {
        if task.scenario.approach.is_none() {
            return Err(ConfigError(
                "dubins needs the approach scenario: set scenario.approach.enabled=true (e.g. --config configs/approach.yaml)".into(),
            ));
        }
        Ok(DubinsPolicy {
            pursuit: PursuitPolicy::new(task),
            radius: task.turn_radius,
            step: task.v0 * task.dt,
            d_min: task.d_min,
            psi_f_at: task.observer.psi_f_at(),
            plans: vec![],
        })
    }

    /// The plan from a UAV `d` metres from the target on azimuth ψ_T (UAV→target),
    /// heading ψ, asked to arrive on ψ_f.
    pub fn plan(&self, d: f64, psi_t: f64, psi: f64, psi_f: f64) -> Path {
        // The UAV sits at −d·u(ψ_T) from the target, u(a) = (cos a, −sin a).
        let from = Pose {
            x: -d * psi_t.cos(),
            z: d * psi_t.sin(),
            psi,
        };
        shortest(from, Approach::aim(psi_f, self.d_min), self.radius)
    }

    /// Action of env i at decision `k` of its episode, from its raw fields.
    fn act_one(&mut self, i: usize, k: u32, o: &[f32]) -> usize {
        let (d, psi_t, psi) = (o[0] as f64, o[1] as f64, o[2] as f64);
        let psi_f = o[self.psi_f_at] as f64;
        let (x, z) = (-d * psi_t.cos(), d * psi_t.sin());
        let on_plan = self.plans[i].as_ref().is_some_and(|(p, k0)| {
            let q = p.pose_at(self.step * (k - k0) as f64);
            k > *k0 && (q.x - x).hypot(q.z - z) <= Self::REPLAN_M
        });
        if k == 0 || !on_plan {
            self.plans[i] = Some((self.plan(d, psi_t, psi, psi_f), k));
        }
        let (p, k0) = self.plans[i].as_ref().expect("planned above");
        let want = p.pose_at(self.step * (k + 1 - k0) as f64).psi;
        self.pursuit.action_for(bearing(want, psi))
    }
}

impl Policy for DubinsPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.plans.resize(obs.n, None);
        for (i, a) in actions.iter_mut().enumerate() {
            *a = self.act_one(i, obs.steps[i], obs.raw_row(i));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "dubins".into()
    }
}

/// Names of the built-in baselines, in report order.
pub const BASELINES: [&str; 4] = ["pursuit", "random", "wind_pursuit", "dubins"];

/// The baselines that apply to `task` (SPEC §9, §10): pursuit and random always,
/// wind-corrected pursuit with wind, the Dubins follower with the approach heading.
pub fn applicable_baselines(task: &Task) -> Vec<&'static str> {
    let sc = &task.scenario;
    BASELINES
        .into_iter()
        .filter(|&b| match b {
            "wind_pursuit" => sc.wind.is_some(),
            "dubins" => sc.approach.is_some(),
            _ => true,
        })
        .collect()
}

/// Baseline `name` on `task` (`seed` for the random one); `None` for a name that is
/// not a baseline, an error for one that does not apply to the task.
pub fn baseline(
    name: &str,
    task: &Task,
    seed: u64,
) -> Result<Option<Box<dyn Policy>>, ConfigError> {
    Ok(Some(match name {
        "pursuit" => Box::new(PursuitPolicy::new(task)),
        "random" => Box::new(RandomPolicy::new(task.maneuvers.len(), seed)),
        "wind_pursuit" => Box::new(WindPursuitPolicy::new(task)?),
        "dubins" => Box::new(DubinsPolicy::new(task)?),
        _ => return Ok(None),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn pursuit_turns_towards_the_target_by_thresholds() {
        let p = PursuitPolicy::new(&Task::from_config(&Config::default()));
        let hard = 9.81 * 8f64.sqrt() / 200.0; // rad per 1 s step
        assert_eq!(p.action_for(0.0), 0, "on course: level");
        assert_eq!(p.action_for(1.0), 2, "far left: hard left");
        assert_eq!(p.action_for(-1.0), 1, "far right: hard right");
        assert_eq!(p.action_for(0.5 * hard), 4, "a little left: slight left");
        assert_eq!(p.action_for(-0.5 * hard), 3);
        assert_eq!(p.action_for(0.2 * hard), 0);
    }

    #[test]
    fn the_crab_heading_cancels_the_cross_wind() {
        let mut c = Config::default();
        c.scenario.wind.enabled = true;
        let task = Task::from_config(&c);
        let p = WindPursuitPolicy::new(&task).unwrap();
        for (psi_t, w, psi_w) in [
            (0.0, 50.0, 1.0),
            (2.0, 30.0, 5.0),
            (4.0, 49.0, 4.0),
            (1.0, 0.0, 0.3),
        ] {
            let psi_a = p.crab_heading(psi_t, w, psi_w);
            // Ground velocity v·u(ψ_a) + W has no component across the line of sight
            // and a positive one along it.
            let gx = 200.0 * psi_a.cos() + w * psi_w.cos();
            let gz = -200.0 * psi_a.sin() - w * psi_w.sin();
            let (ux, uz) = (psi_t.cos(), -psi_t.sin());
            assert!((gx * uz - gz * ux).abs() < 1e-9, "cross-track at {psi_t}");
            assert!(gx * ux + gz * uz > 0.0);
        }
        assert!(WindPursuitPolicy::new(&Task::from_config(&Config::default())).is_err());
        assert_eq!(
            applicable_baselines(&task),
            ["pursuit", "random", "wind_pursuit"]
        );
        assert_eq!(
            applicable_baselines(&Task::from_config(&Config::default())),
            ["pursuit", "random"]
        );
    }

    #[test]
    fn the_dubins_follower_flies_its_plan_and_arrives_on_the_heading() {
        use crate::sim::env::{EnvBatch, Outcome, Start, StepOut};
        let mut c = Config::default();
        c.scenario.approach.enabled = true;
        let task = Task::from_config(&c);
        let mut p = DubinsPolicy::new(&task).unwrap();
        // On the approach line, aligned: straight on.
        let straight = p.plan(5000.0, 0.0, 0.0, 0.0);
        assert!((straight.length() - 4100.0).abs() < 1e-6, "{straight:?}");
        // 10 km South heading North, asked to arrive heading South (ψ_f = π): a
        // half turn is needed before the target; the follower must get there.
        let mut start = Start::at(-10_000.0, 0.0, 0.0);
        start.cond.psi_f = std::f64::consts::PI;
        for psi_f in [std::f64::consts::PI, 1.0, 4.0] {
            start.cond.psi_f = psi_f;
            let mut b = EnvBatch::with_starts(task.clone(), 1, vec![start]);
            let mut out = StepOut::default();
            let mut actions = [0usize];
            while b.any_active() {
                p.act(&b.observations(), &mut actions).unwrap();
                b.step(&actions, &mut out);
                if let Some(e) = out.finished.first() {
                    assert_eq!(e.outcome, Outcome::Success, "ψ_f = {psi_f}");
                    let off = crate::sim::observation::wrap_pi(e.psi - psi_f).abs();
                    assert!(off <= 30f64.to_radians() && e.north.hypot(e.east) <= 1000.0);
                    // No slower than the Dubins path to the aim point plus 6 decisions
                    // (whole-decision switching costs up to one per turn, and the
                    // replanned path's start chatters between slight turns).
                    let plan = shortest(
                        Pose {
                            x: -10_000.0,
                            z: 0.0,
                            psi: 0.0,
                        },
                        Pose {
                            x: -900.0 * psi_f.cos(),
                            z: 900.0 * psi_f.sin(),
                            psi: psi_f,
                        },
                        p.radius,
                    );
                    assert!(
                        (e.steps as f64) <= plan.length() / 200.0 + 6.0,
                        "{} steps, plan {} s, ψ_f {psi_f}",
                        e.steps,
                        plan.length() / 200.0
                    );
                }
            }
        }
        assert!(DubinsPolicy::new(&Task::from_config(&Config::default())).is_err());
    }
}
