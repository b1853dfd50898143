//! The `pursuit` baseline (SPEC §9): turn towards the target by bearing thresholds;
//! on a route, `waypoint_pursuit` (SPEC §13.1): the same rule on the current waypoint,
//! which is what the observation's `D_T`, `ψ_T` describe there.

use crate::policy::Policy;
use crate::sim::observation::{bearing, Observations};
use crate::sim::task::Task;

/// Geometric pursuit: the maneuver whose one-step heading change best matches the
/// bearing to the target. With the default library this turns hard while
/// |Δψ| exceeds ¾ of a hard step, slightly down to ¼ of one, and flies level inside.
pub struct PursuitPolicy {
    /// Heading change of each maneuver over one decision at v0, rad.
    step_turn: Vec<f64>,
    name: &'static str,
}

impl PursuitPolicy {
    /// `pursuit`, or `waypoint_pursuit` on a route.
    pub fn new(task: &Task) -> PursuitPolicy {
        let step_turn = task
            .maneuvers
            .maneuvers
            .iter()
            .map(|m| m.turn_accel / task.v0 * task.dt)
            .collect();
        let name = if task.scenario.route.is_some() {
            "waypoint_pursuit"
        } else {
            "pursuit"
        };
        PursuitPolicy { step_turn, name }
    }

    /// Action for bearing Δψ (rad, > 0 = target to the left).
    pub fn action_for(&self, dpsi: f64) -> usize {
        self.action_among(dpsi, |_| true)
    }

    /// Minus each maneuver's miss of bearing Δψ, into `out` (the safety filter's
    /// scores: their best is [`Self::action_for`]'s choice).
    pub fn scores_for(&self, dpsi: f64, out: &mut [f64]) {
        for (s, &turn) in out.iter_mut().zip(&self.step_turn) {
            *s = -(dpsi - turn).abs();
        }
    }

    /// The action of [`Self::action_for`] among those `allowed` says (the first, in
    /// library order, on a tie); `action_for`'s where none is.
    pub fn action_among(&self, dpsi: f64, allowed: impl Fn(usize) -> bool) -> usize {
        let off = |a: usize| (dpsi - self.step_turn[a]).abs();
        let mut best: Option<usize> = None;
        for a in (0..self.step_turn.len()).filter(|&a| allowed(a)) {
            if best.is_none_or(|b| off(a) < off(b)) {
                best = Some(a);
            }
        }
        best.unwrap_or_else(|| self.action_for(dpsi))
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
        self.name.into()
    }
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
}
