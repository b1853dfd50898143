//! S independent learners as one: seeds as a batch dimension.
//!
//! Every seed's online and target critic is a row of one `[S, P]` tensor, so each
//! layer of all S critics is one `baddbmm`, the gradient one backward, torch's Adam one
//! step over the stacked parameter. Adam is elementwise and every seed of a batch takes
//! its gradient steps in lockstep (same config, same env steps), so seed k's update is
//! its own: same step count, same learning rate, its own moments. What is not
//! elementwise is per seed: the Double-DQN targets and slopes (host-side, as
//! [`Learner`](crate::agent::learner::Learner) computes them), the gradient-norm clip,
//! the ε-greedy draws. A seed that finishes or diverges is retired: the stack is
//! rebuilt without its rows, so it stops changing, its moments too.

use crate::agent::adam::{Adam, AdamState};
use crate::agent::critic::{layer_shapes, mlp_stacked, stacked_views, Critic};
use crate::agent::learner::{
    copy_out, device, learning_rate, margin_loss_of, td_and_slopes, Diverged, LearnStats,
    LearnerCounters, LearnerState, QValues, TdRule,
};
use crate::agent::replay::Batch;
use crate::agent::shield::Shield;
use crate::config::{AgentConfig, Config};
use anyhow::{bail, Context, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use tch::{nn, Device, Kind, Tensor};

/// S learners of one config (but the seed) with stacked parameters.
pub struct StackedLearner {
    /// Holds `online` (the one parameter Adam updates).
    _vs: nn::VarStore,
    /// `[S, P]`: row k is seed k's online critic, in [`Critic`]'s flat layout.
    online: Tensor,
    /// `[S, P]`: the target critics.
    target: Tensor,
    opt: Adam,
    shapes: Vec<(i64, i64)>,
    hidden: Vec<usize>,
    obs_dim: usize,
    n_actions: usize,
    dueling: bool,
    shield: Option<Shield>,
    margin: Option<(f32, f32)>,
    cfg: AgentConfig,
    /// Gradient steps taken, the same for every seed.
    grad_steps: u64,
    /// Each seed's ε-greedy draws, as its single learner's.
    rngs: Vec<ChaCha8Rng>,
    dev: Device,
    buf: Buffers,
}

#[derive(Default)]
struct Buffers {
    states: Vec<f32>,
    q_next: Vec<f32>,
    q: Vec<f32>,
    dq: Vec<f32>,
    dq_seed: Vec<f32>,
    explore: Vec<bool>,
}

/// The rows of `t: [S, P]` but `skip`, as a new tensor.
fn without_row(t: &Tensor, skip: usize) -> Tensor {
    let n = t.size()[0];
    let keep: Vec<i64> = (0..n).filter(|&i| i != skip as i64).collect();
    t.index_select(0, &Tensor::from_slice(&keep).to_device(t.device()))
}

impl StackedLearner {
    /// Stacks the learners saved in `states` (fresh ones from `Learner::new(..).state()`,
    /// or a batch's checkpoints), all of `cfg`'s shape and at the same gradient step.
    pub fn from_states(cfg: &Config, n_actions: usize, states: &[LearnerState]) -> Result<Self> {
        let a = &cfg.agent;
        let dev = device(a)?;
        crate::runtime::configure_torch(a.threads);
        let obs_dim = crate::sim::task::Task::from_config(cfg).obs_dim();
        let Some(first) = states.first() else {
            bail!("a batch needs at least one seed");
        };
        let steps = first.counters.grad_steps;
        if states.iter().any(|s| s.counters.grad_steps != steps) {
            bail!("the seeds of a batch must be at the same gradient step (their checkpoints were written at different points; resume each folder on its own)");
        }
        let rows = |pick: &dyn Fn(&LearnerState) -> &[(String, Tensor)]| -> Result<Tensor> {
            let mut flats = vec![];
            for s in states {
                let mut c = Critic::zeros(obs_dim, &a.hidden, n_actions, a.dueling, dev);
                c.load_named(pick(s))?;
                flats.push(c.flat().detach().copy());
            }
            Ok(Tensor::stack(&flats, 0))
        };
        let online_rows = rows(&|s| &s.online)?;
        let target = rows(&|s| &s.target)?;
        let vs = nn::VarStore::new(dev);
        let online = vs.root().var_copy("online", &online_rows);
        let mut opt = Adam::new(&online, a.lr).context("cannot build Adam")?;
        let adams: Vec<&AdamState> = states.iter().filter_map(|s| s.adam.as_ref()).collect();
        if !adams.is_empty() {
            if adams.len() != states.len() || adams.iter().any(|m| m.step != adams[0].step) {
                bail!("the seeds' optimiser states are at different steps");
            }
            let m: Vec<Tensor> = adams.iter().map(|m| m.exp_avg.to_device(dev)).collect();
            let v: Vec<Tensor> = adams.iter().map(|m| m.exp_avg_sq.to_device(dev)).collect();
            opt.restore(&AdamState {
                step: adams[0].step,
                exp_avg: Tensor::stack(&m, 0),
                exp_avg_sq: Tensor::stack(&v, 0),
            })?;
        }
        Ok(StackedLearner {
            _vs: vs,
            online,
            target,
            opt,
            shapes: layer_shapes(obs_dim, &a.hidden, n_actions + usize::from(a.dueling)),
            hidden: a.hidden.clone(),
            obs_dim,
            n_actions,
            dueling: a.dueling,
            shield: Shield::of(cfg),
            margin: margin_loss_of(cfg),
            cfg: a.clone(),
            grad_steps: steps,
            rngs: states.iter().map(|s| s.counters.rng.clone()).collect(),
            dev,
            buf: Buffers::default(),
        })
    }

    /// Seeds in the stack.
    pub fn len(&self) -> usize {
        self.rngs.len()
    }

    /// Whether no seed is left.
    pub fn is_empty(&self) -> bool {
        self.rngs.is_empty()
    }

    /// Gradient steps taken (every seed's).
    pub fn grad_steps(&self) -> u64 {
        self.grad_steps
    }

    /// A critic holding row `k` of `flat` (with the instant filter of training).
    fn critic_of(&self, flat: &Tensor, k: usize) -> Critic {
        let mut c = Critic::zeros(
            self.obs_dim,
            &self.hidden,
            self.n_actions,
            self.dueling,
            self.dev,
        );
        c.set_flat(&flat.get(k as i64));
        c.with_shield(self.shield)
    }

    /// Seed `k`'s online critic, as a single run's (held-out evaluation, `best.pt`).
    pub fn online(&self, k: usize) -> Critic {
        tch::no_grad(|| self.critic_of(&self.online, k))
    }

    /// Seed `k`'s learner state: exactly what its single run's checkpoint holds.
    pub fn state(&self, k: usize) -> LearnerState {
        tch::no_grad(|| LearnerState {
            online: self.critic_of(&self.online, k).named_copy(),
            target: self.critic_of(&self.target, k).named_copy(),
            adam: self.opt.state().map(|s| AdamState {
                step: s.step,
                exp_avg: s.exp_avg.get(k as i64).to_device(Device::Cpu).contiguous(),
                exp_avg_sq: s
                    .exp_avg_sq
                    .get(k as i64)
                    .to_device(Device::Cpu)
                    .contiguous(),
            }),
            counters: LearnerCounters {
                grad_steps: self.grad_steps,
                rng: self.rngs[k].clone(),
            },
        })
    }

    /// Removes seed `k` from the stack (finished or diverged): the others' rows,
    /// moments and draws are moved, not recomputed.
    pub fn retire(&mut self, k: usize) -> Result<()> {
        tch::no_grad(|| -> Result<()> {
            let online = without_row(&self.online.detach(), k);
            let target = without_row(&self.target, k);
            let adam = self.opt.state().map(|s| AdamState {
                step: s.step,
                exp_avg: without_row(&s.exp_avg, k),
                exp_avg_sq: without_row(&s.exp_avg_sq, k),
            });
            self.rngs.remove(k);
            if self.rngs.is_empty() {
                return Ok(());
            }
            let vs = nn::VarStore::new(self.dev);
            self.online = vs.root().var_copy("online", &online);
            self.opt = Adam::new(&self.online, self.cfg.lr).context("cannot build Adam")?;
            if let Some(s) = adam {
                self.opt.restore(&s)?;
            }
            self._vs = vs;
            self.target = target;
            Ok(())
        })
    }

    /// ε-greedy actions of every seed: `obs` holds seed 0's `n` encoded observations,
    /// then seed 1's, …; one stacked forward pass. Each seed draws from its own
    /// generator exactly what its single learner draws.
    pub fn act(&mut self, obs: &[f32], n: usize, eps: f64, actions: &mut [usize]) {
        let s = self.len();
        let explore = &mut self.buf.explore;
        explore.clear();
        for rng in &mut self.rngs {
            explore.extend((0..n).map(|_| rng.gen::<f64>() < eps));
        }
        let (d, n_a) = (self.obs_dim, self.n_actions);
        if explore.iter().any(|&e| !e) {
            let q = tch::no_grad(|| {
                let x = Tensor::from_slice(obs)
                    .view([s as i64, n as i64, d as i64])
                    .to_device(self.dev);
                let layers = stacked_views(&self.online.detach(), &self.shapes);
                mlp_stacked(&x, &layers, self.dueling)
            });
            copy_out(&q, &mut self.buf.q);
            for (i, a) in actions.iter_mut().enumerate() {
                let row = &self.buf.q[i * n_a..(i + 1) * n_a];
                *a = match self.shield {
                    Some(sh) => sh.argmax(row, &obs[i * d..(i + 1) * d]),
                    None => (0..n_a).fold(0, |b, j| if row[j] > row[b] { j } else { b }),
                };
            }
        }
        for (i, a) in actions.iter_mut().enumerate() {
            if self.buf.explore[i] {
                let rng = &mut self.rngs[i / n];
                *a = match self.shield {
                    Some(sh) => sh.random(&obs[i * d..(i + 1) * d], rng),
                    None => rng.gen_range(0..n_a),
                };
            }
        }
    }

    /// One gradient step of every seed, seed k on `batches[k]`; `|δ|` of seed k into
    /// `td[k]`. A seed whose Q-values or loss are not finite gets its error and no
    /// step is taken for anyone: retire it and call again with the others' batches.
    pub fn learn(
        &mut self,
        batches: &[Batch],
        td: &mut [Vec<f32>],
    ) -> Result<Vec<LearnStats>, Vec<(usize, Diverged)>> {
        let s = self.len();
        assert_eq!(batches.len(), s, "one batch per seed");
        let k = batches[0].index.len();
        let (d, n_a) = (self.obs_dim as i64, self.n_actions);
        let (s64, k64) = (s as i64, k as i64);
        let st = &mut self.buf.states;
        st.clear();
        for b in batches {
            st.extend_from_slice(&b.obs);
        }
        for _ in 0..2 {
            for b in batches {
                st.extend_from_slice(&b.next_obs);
            }
        }
        let states = Tensor::from_slice(st).to_device(self.dev);
        let obs = states.narrow(0, 0, s64 * k64 * d).view([s64, k64, d]);
        let next = states
            .narrow(0, s64 * k64 * d, 2 * s64 * k64 * d)
            .view([2 * s64, k64, d]);
        let q_next = tch::no_grad(|| {
            let both = Tensor::cat(&[&self.online.detach(), &self.target], 0);
            mlp_stacked(&next, &stacked_views(&both, &self.shapes), self.dueling)
        });
        copy_out(&q_next, &mut self.buf.q_next);
        let q = mlp_stacked(
            &obs,
            &stacked_views(&self.online, &self.shapes),
            self.dueling,
        );
        copy_out(&q, &mut self.buf.q);

        let rule = TdRule {
            n_actions: n_a,
            obs_dim: self.obs_dim,
            shield: self.shield,
            margin: self.margin,
            loss: self.cfg.loss,
        };
        let per = k * n_a;
        let (mut stats, mut diverged) = (vec![], vec![]);
        self.buf.dq.clear();
        for (i, b) in batches.iter().enumerate() {
            let qv = QValues {
                next_online: &self.buf.q_next[i * per..(i + 1) * per],
                next_target: &self.buf.q_next[(s + i) * per..(s + i + 1) * per],
                taken: &self.buf.q[i * per..(i + 1) * per],
            };
            let dq = &mut self.buf.dq_seed;
            match td_and_slopes(&rule, b, &qv, self.grad_steps, dq, &mut td[i]) {
                Ok(x) => stats.push(x),
                Err(e) => diverged.push((i, e)),
            }
            self.buf.dq.extend_from_slice(dq);
        }
        if !diverged.is_empty() {
            return Err(diverged);
        }
        let dq = Tensor::from_slice(&self.buf.dq)
            .view([s64, k64, n_a as i64])
            .to_device(self.dev);
        self.opt.zero_grad().expect("zero_grad");
        if self.cfg.lr_decay_steps > 0 {
            self.opt.set_lr(learning_rate(&self.cfg, self.grad_steps));
        }
        (&q * &dq).sum(Kind::Float).backward();
        if let Some(c) = self.cfg.grad_clip {
            self.clip_grad_norms(c);
        }
        self.opt.step().expect("Adam step");
        self.grad_steps += 1;
        self.update_targets();
        Ok(stats)
    }

    /// Each seed's gradient scaled to L2 norm `max` when longer: the single critic's
    /// rule ([`Critic::clip_grad_norm`]) row by row, in one multiply.
    fn clip_grad_norms(&self, max: f64) {
        tch::no_grad(|| {
            let mut g = self.online.grad();
            let norms = g.norm_scalaropt_dim(2.0, [1i64].as_slice(), true);
            let norms: Vec<f32> =
                Vec::try_from(norms.flatten(0, -1).to_device(Device::Cpu)).expect("float norms");
            let coefs: Vec<f32> = norms
                .iter()
                .map(|&n| {
                    let c = max / (f64::from(n) + 1e-6);
                    if c < 1.0 {
                        c as f32
                    } else {
                        1.0
                    }
                })
                .collect();
            if coefs.iter().any(|&c| c < 1.0) {
                let c = Tensor::from_slice(&coefs)
                    .view([self.len() as i64, 1])
                    .to_device(self.dev);
                let _ = g.g_mul_(&c);
            }
        })
    }

    /// Hard copies every C gradient steps, or a soft τ-update after every step.
    fn update_targets(&mut self) {
        tch::no_grad(|| match self.cfg.tau {
            Some(tau) => {
                let next = &self.online.detach() * tau + &self.target * (1.0 - tau);
                self.target.copy_(&next);
            }
            None => {
                if self
                    .grad_steps
                    .is_multiple_of(self.cfg.target_update_every as u64)
                {
                    self.target.copy_(&self.online.detach());
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::learner::Learner;

    /// Seed `s`'s batch `t`: varied states, actions, rewards, terminations, weights
    /// and demonstration rows, different for every seed and step.
    fn batch(s: usize, t: usize, k: usize) -> Batch {
        let f = |i: usize, w: f32| ((i as f32 + 1.0) * w + (s * 31 + t * 7) as f32).sin();
        Batch {
            index: (0..k).collect(),
            obs: (0..k * 3).map(|i| f(i, 0.37)).collect(),
            action: (0..k).map(|i| ((i + s + t) * 7 % 5) as i64).collect(),
            reward: (0..k).map(|i| f(i, 1.3) * 2.0).collect(),
            next_obs: (0..k * 3).map(|i| f(i, 0.91)).collect(),
            discount: (0..k).map(|i| [0.0, 0.99, 0.970299][i % 3]).collect(),
            weight: (0..k).map(|i| 0.2 + (i % 3) as f32 * 0.4).collect(),
            demonstration: (0..k).map(|i| i % 4 == 1).collect(),
        }
    }

    /// Under every option of the learner (soft and hard target updates, Huber and
    /// squared loss, dueling head, clipping that bites, the margin loss), S stacked
    /// learners take exactly the steps of S single ones, and a retired seed's
    /// neighbours go on as before.
    #[test]
    fn stacked_steps_are_the_single_learners_steps() {
        let variants: [&[&str]; 4] = [
            &[],
            &["agent.tau=0.05", "agent.loss=huber", "agent.grad_clip=0.05"],
            &["agent.dueling=true", "agent.target_update_every=3"],
            &[
                "replay.demonstrations.policy=pursuit",
                "replay.demonstrations.margin=0.3",
                "agent.grad_clip=null",
            ],
        ];
        for sets in variants {
            let mut sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            sets.push("agent.hidden=[64, 64]".into());
            let base = Config::from_yaml("", &sets).unwrap();
            let cfgs: Vec<Config> = [3u64, 8, 11]
                .iter()
                .map(|&s| {
                    let mut c = base.clone();
                    c.seed = s;
                    c
                })
                .collect();
            let mut singles: Vec<Learner> =
                cfgs.iter().map(|c| Learner::new(c, 5).unwrap()).collect();
            let states: Vec<LearnerState> = singles.iter().map(Learner::state).collect();
            let mut stacked = StackedLearner::from_states(&base, 5, &states).unwrap();
            let mut alive: Vec<usize> = (0..3).collect();
            for t in 0..12 {
                if t == 6 {
                    stacked.retire(1).unwrap();
                    alive.remove(1);
                }
                let batches: Vec<Batch> = alive.iter().map(|&s| batch(s, t, 64)).collect();
                let mut td = vec![vec![]; alive.len()];
                let stats = stacked.learn(&batches, &mut td).unwrap();
                for (row, &s) in alive.iter().enumerate() {
                    let mut want = vec![];
                    let one = singles[s].learn(&batches[row], &mut want).unwrap();
                    assert_eq!(stats[row], one, "{sets:?} seed {s} step {t}");
                    assert_eq!(td[row], want);
                }
            }
            for (row, &s) in alive.iter().enumerate() {
                let (a, b) = (stacked.state(row), singles[s].state());
                for (x, y) in a
                    .online
                    .iter()
                    .zip(&b.online)
                    .chain(a.target.iter().zip(&b.target))
                {
                    assert!(x.1.equal(&y.1), "{sets:?} seed {s}: {}", x.0);
                }
                let (ma, mb) = (a.adam.unwrap(), b.adam.unwrap());
                assert!(ma.exp_avg.equal(&mb.exp_avg) && ma.exp_avg_sq.equal(&mb.exp_avg_sq));
                assert_eq!(a.counters, b.counters);
            }
        }
    }

    /// Acting: each seed's ε draws and greedy choices are its single learner's.
    #[test]
    fn stacked_actions_are_the_single_learners_actions() {
        let base = Config::from_yaml("", &["agent.hidden=[16, 16]".into()]).unwrap();
        let mut singles: Vec<Learner> = [5u64, 9]
            .iter()
            .map(|&s| {
                let mut c = base.clone();
                c.seed = s;
                Learner::new(&c, 5).unwrap()
            })
            .collect();
        let states: Vec<LearnerState> = singles.iter().map(Learner::state).collect();
        let mut stacked = StackedLearner::from_states(&base, 5, &states).unwrap();
        let n = 6;
        for (t, eps) in [0.0, 0.3, 1.0, 0.5].into_iter().enumerate() {
            let obs: Vec<f32> = (0..2 * n * 3)
                .map(|i| (i as f32 * 0.3 + t as f32).sin())
                .collect();
            let mut got = vec![0; 2 * n];
            stacked.act(&obs, n, eps, &mut got);
            for (s, l) in singles.iter_mut().enumerate() {
                let mut want = vec![0; n];
                l.act(&obs[s * n * 3..(s + 1) * n * 3], n, eps, &mut want);
                assert_eq!(got[s * n..(s + 1) * n], want[..], "seed row {s}, ε {eps}");
            }
        }
    }
}
