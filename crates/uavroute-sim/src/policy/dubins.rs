//! The `dubins` follower baseline of the approach scenario (SPEC §10.1).

use crate::config::ConfigError;
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::dubins::{shortest, Path, Pose};
use crate::sim::observation::{bearing, Observations};
use crate::sim::scenario::Approach;
use crate::sim::task::Task;

/// The Dubins follower of the approach scenario (SPEC §10.1): when an episode starts
/// it plans the shortest Dubins path (hard-turn radius) to the approach line's aim
/// point ([`Approach::aim`]: 0.9·D_min before the target, heading ψ_f) and tracks it
/// with the discrete maneuvers: each decision it turns like [`PursuitPolicy`] towards
/// the plan's heading one decision ahead. Whole-decision switching makes the UAV drift
/// off the plan; when it is more than [`DubinsPolicy::REPLAN_M`] from where the plan
/// says, it replans from where it is.
///
/// In wind it plans in the air frame (Techy & Woolsey 2009), where the UAV flies
/// Dubins paths at v0 and the aim point drifts at −W: the plan is the path to the aim
/// point as it stands at the first arrival time T with `L(aim − W·T) ≤ v0·T`, and the
/// tracked ground position is the path's air position plus `W·t`. Without wind this is
/// the calm plan, bit for bit.
pub struct DubinsPolicy {
    pursuit: PursuitPolicy,
    radius: f64,
    v: f64,
    dt: f64,
    d_min: f64,
    /// Latest arrival a plan may aim for, s (the episode's time limit).
    t_max: f64,
    psi_f_at: usize,
    /// Index of the wind speed in the raw fields, when the task has wind.
    wind_at: Option<usize>,
    /// Per env: the plan, the decision it was made at, and the wind it assumed.
    plans: Vec<Option<Plan>>,
}

/// A plan in the air frame of the decision it was made at, centred on the target.
#[derive(Debug, Clone)]
struct Plan {
    path: Path,
    k0: u32,
    wind: (f64, f64),
}

impl Plan {
    /// Ground position and air heading the plan expects `k` decisions into the episode.
    fn at(&self, k: u32, v: f64, dt: f64) -> (f64, f64, f64) {
        let t = f64::from(k.saturating_sub(self.k0)) * dt;
        let q = self.path.pose_at(v * t);
        (q.x + self.wind.0 * t, q.z + self.wind.1 * t, q.psi)
    }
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
            v: task.v0,
            dt: task.dt,
            d_min: task.d_min,
            t_max: f64::from(task.max_steps) * task.dt,
            psi_f_at: task.observer.psi_f_at(),
            wind_at: task.scenario.wind.map(|_| task.observer.wind_at()),
            plans: vec![],
        })
    }

    /// The calm plan from a UAV `d` metres from the target on azimuth ψ_T
    /// (UAV→target), heading ψ, asked to arrive on ψ_f.
    pub fn plan(&self, d: f64, psi_t: f64, psi: f64, psi_f: f64) -> Path {
        self.plan_in_wind(d, psi_t, psi, psi_f, (0.0, 0.0))
    }

    /// The plan in the air frame of now, for a ground wind `w` (North, East, m/s).
    pub fn plan_in_wind(&self, d: f64, psi_t: f64, psi: f64, psi_f: f64, w: (f64, f64)) -> Path {
        // The UAV sits at −d·u(ψ_T) from the target, u(a) = (cos a, −sin a); the
        // frame's origin is the target.
        let from = Pose {
            x: -d * psi_t.cos(),
            z: d * psi_t.sin(),
            psi,
        };
        let aim = Approach::aim(psi_f, self.d_min);
        if w == (0.0, 0.0) {
            return shortest(from, aim, self.radius);
        }
        let drifted = |t: f64| Pose {
            x: aim.x - w.0 * t,
            z: aim.z - w.1 * t,
            psi: aim.psi,
        };
        let slack = |t: f64| shortest(from, drifted(t), self.radius).length() - self.v * t;
        let t = first_root(slack, self.dt, self.t_max).unwrap_or(0.0);
        shortest(from, drifted(t), self.radius)
    }

    /// Action of env i at decision `k` of its episode, from its raw fields.
    fn act_one(&mut self, i: usize, k: u32, o: &[f32]) -> usize {
        let (d, psi_t, psi) = (o[0] as f64, o[1] as f64, o[2] as f64);
        let psi_f = o[self.psi_f_at] as f64;
        let wind = self.wind_at.map_or((0.0, 0.0), |at| {
            let (w, dir) = (o[at] as f64, o[at + 1] as f64);
            (w * dir.cos(), -w * dir.sin())
        });
        let (x, z) = (-d * psi_t.cos(), d * psi_t.sin());
        let on_plan = self.plans[i].as_ref().is_some_and(|p| {
            let (px, pz, _) = p.at(k, self.v, self.dt);
            (px - x).hypot(pz - z) <= Self::REPLAN_M
        });
        if !on_plan {
            self.plans[i] = Some(Plan {
                path: self.plan_in_wind(d, psi_t, psi, psi_f, wind),
                k0: k,
                wind,
            });
        }
        let p = self.plans[i].as_ref().expect("planned above");
        let (_, _, want) = p.at(k + 1, self.v, self.dt);
        self.pursuit.action_for(bearing(want, psi))
    }
}

/// The first t in (0, t_max] where `f` turns ≤ 0: scanned every `step`, then bisected
/// to a millisecond. `None` when `f` stays positive.
fn first_root(f: impl Fn(f64) -> f64, step: f64, t_max: f64) -> Option<f64> {
    let mut lo = 0.0;
    while lo < t_max {
        let hi = (lo + step).min(t_max);
        if f(hi) <= 0.0 {
            let (mut a, mut b) = (lo, hi);
            while b - a > 1e-3 {
                let m = 0.5 * (a + b);
                if f(m) <= 0.0 {
                    b = m
                } else {
                    a = m
                }
            }
            return Some(b);
        }
        lo = hi;
    }
    None
}

impl Policy for DubinsPolicy {
    fn begin_episode(&mut self, env: usize) {
        if let Some(p) = self.plans.get_mut(env) {
            *p = None;
        }
    }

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn the_dubins_follower_flies_its_plan_and_arrives_on_the_heading() {
        use crate::sim::batch::{EnvBatch, StepOut};

        use crate::sim::task::{Outcome, Start};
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
                    let off = crate::sim::angles::wrap_pi(e.psi - psi_f).abs();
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
