//! The PER-DDQN learner (SPEC §6, paper eq. 17–21, Table II): online and target
//! critics, Double-DQN targets, the importance-weighted loss, torch's Adam,
//! target-network updates and ε-greedy action selection.

use crate::agent::adam::{Adam, AdamState};
use crate::agent::critic::{Critic, PairedCritics};
use crate::agent::replay::Batch;
use crate::agent::shield::Shield;
use crate::config::{AgentConfig, Config, ConfigError, Loss};
use crate::seeding::{derived_seed, stream_rng, Domain};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

/// Serialises seeding and initialisation of torch's global generator.
static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Training stopped on a number that is not finite.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("non-finite {what} ({value}) at gradient step {step}: the learner diverged; lower agent.lr, set agent.grad_clip or agent.loss: huber")]
pub struct Diverged {
    pub what: &'static str,
    pub value: f32,
    /// The gradient step that would have used it (1-based; not taken).
    pub step: u64,
}

/// Scalars of one gradient step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LearnStats {
    pub loss: f32,
    pub mean_abs_td: f32,
    pub mean_q: f32,
}

/// Online and target critics with their optimiser.
pub struct Learner {
    online: Critic,
    target: Critic,
    /// Both critics stacked for the batched target pass; reloaded every step.
    pair: PairedCritics,
    opt: Adam,
    cfg: AgentConfig,
    /// DQfD's large-margin loss on demonstration rows: `(l, λ)`; `None` without
    /// demonstrations or with λ = 0.
    margin: Option<(f32, f32)>,
    /// Gradient steps taken so far (drives the hard target-copy schedule).
    grad_steps: u64,
    /// ε-greedy draws.
    rng: ChaCha8Rng,
    /// Reused per-step buffers (no allocation in the hot loop).
    buf: Buffers,
}

/// The learner's counters and RNG (the JSON side of its checkpoint state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerCounters {
    pub grad_steps: u64,
    pub rng: ChaCha8Rng,
}

/// Everything the learner owns, for checkpoints: both critics' weights (named as in
/// [`Critic::named_params`]), Adam's state and the counters.
#[derive(Debug)]
pub struct LearnerState {
    pub online: Vec<(String, Tensor)>,
    pub target: Vec<(String, Tensor)>,
    /// `None` before the first gradient step.
    pub adam: Option<AdamState>,
    pub counters: LearnerCounters,
}

/// Flat host-side buffers of one gradient step.
#[derive(Default)]
struct Buffers {
    /// `[s; s'; s']`: the online net's input, then `s'` once per critic of the twin.
    states: Vec<f32>,
    /// `[2, k, A]` Q-values on `s'`: online, then target.
    q_next: Vec<f32>,
    /// `[k, A]` Q-values of the online net on `s`.
    q: Vec<f32>,
    /// `[k, A]` ∂loss/∂Q, non-zero only at the taken actions.
    dq: Vec<f32>,
    /// Per-env exploration draws of one `act` call.
    explore: Vec<bool>,
}

/// Resolves `agent.device`, failing clearly when CUDA is asked for and absent.
pub fn device(cfg: &AgentConfig) -> Result<Device, ConfigError> {
    match cfg.device.as_str() {
        "cuda" if tch::Cuda::is_available() => Ok(Device::Cuda(0)),
        "cuda" => Err(ConfigError(
            "agent.device = cuda, but libtorch sees no CUDA device on this machine; set agent.device: cpu".into(),
        )),
        _ => Ok(Device::Cpu),
    }
}

/// Double-DQN target of one transition (SPEC §6, eq. 19–20):
/// `y = r + γ·(1 − done)·Q(s', argmax_a Q(s', a; θ); θ⁻)`, with `discount = γ·(1 − done)`.
/// The online net picks the action, the target net values it; ties go to the first.
/// With a shield and the encoded `s'`, the argmax is over the maneuvers it allows
/// there: the target of the shielded policy.
pub fn ddqn_target(
    q_next_online: &[f32],
    q_next_target: &[f32],
    shield: Option<(Shield, &[f32])>,
    reward: f32,
    discount: f32,
) -> f32 {
    let best = match shield {
        Some((s, next)) => s.argmax(q_next_online, next),
        None => (0..q_next_online.len()).fold(0, |b, a| {
            if q_next_online[a] > q_next_online[b] {
                a
            } else {
                b
            }
        }),
    };
    reward + discount * q_next_target[best]
}

/// Per-sample loss `ℓ(δ)` and its derivative `ℓ'(δ)` for `δ = q − y`: the squared
/// error (eq. 21) or the Huber loss with threshold 1.
fn loss_and_slope(loss: Loss, d: f32) -> (f32, f32) {
    match loss {
        Loss::Mse => (d * d, 2.0 * d),
        Loss::Huber if d.abs() <= 1.0 => (0.5 * d * d, d),
        Loss::Huber => (d.abs() - 0.5, d.signum()),
    }
}

/// The PER-DDQN loss (SPEC §6, paper eq. 19–21) as plain tensor ops: the definition
/// that [`Learner::learn`]'s fast path computes (one forward pass of both critics on
/// the stacked batch, ∂loss/∂Q derived by hand), and the oracle its test checks the
/// gradient against. Double-DQN target `y = r + discount·Q(s', argmax_a Q(s', a; θ); θ⁻)`
/// (no gradient through y), importance-weighted mean of `ℓ(Q(s, a; θ) − y)`.
///
/// # Shapes
/// `b.obs`, `b.next_obs`: `[k, obs_dim]` row-major; `b.action`, `b.reward`,
/// `b.discount`, `b.weight`: `[k]`; returns a scalar.
pub fn ddqn_loss(online: &Critic, target: &Critic, b: &Batch, loss: Loss) -> Tensor {
    let k = b.index.len() as i64;
    let t = |v: &[f32]| Tensor::from_slice(v);
    let d = b.obs.len() as i64 / k.max(1);
    let (obs, next) = (t(&b.obs).view([k, d]), t(&b.next_obs).view([k, d]));
    let y = tch::no_grad(|| {
        let a_star = online.forward(&next).argmax(1, true);
        let q_next = target
            .forward(&next)
            .gather(1, &a_star, false)
            .squeeze_dim(1);
        t(&b.reward) + t(&b.discount) * q_next
    });
    let action = Tensor::from_slice(&b.action).unsqueeze(1);
    let q = online
        .forward_train(&obs)
        .gather(1, &action, false)
        .squeeze_dim(1);
    let per_sample = match loss {
        Loss::Mse => (&q - &y).square(),
        Loss::Huber => q.huber_loss(&y, tch::Reduction::None, 1.0),
    };
    (per_sample * t(&b.weight)).mean(Kind::Float)
}

/// `(l, λ)` of the large-margin loss, when demonstrations are configured with λ > 0.
pub(crate) fn margin_loss_of(cfg: &Config) -> Option<(f32, f32)> {
    let d = &cfg.replay.demonstrations;
    (d.policy.is_some() && d.margin_weight > 0.0)
        .then_some((d.margin as f32, d.margin_weight as f32))
}

/// DQfD's large-margin loss (Hester et al. 2018, eq. 2) as plain tensor ops, the
/// oracle of the hand-derived slopes: `λ/k · Σ_demo (max_a [Q(s, a) + l·(a ≠ a_E)] −
/// Q(s, a_E))` over the batch's demonstration rows, not importance-weighted (it is a
/// supervised term, not a sampled TD target). With the critic's wall shield the max
/// is over the maneuvers it allows, and a row whose demonstrated maneuver it forbids
/// (a wall-blind demonstrator's) teaches nothing.
pub fn margin_loss(online: &Critic, b: &Batch, margin: f32, weight: f32) -> Tensor {
    let k = b.index.len() as i64;
    let d = b.obs.len() as i64 / k.max(1);
    let obs = Tensor::from_slice(&b.obs).view([k, d]);
    let q = online.forward_train(&obs);
    let action = Tensor::from_slice(&b.action).unsqueeze(1);
    let l = (action.one_hot(q.size()[1]).to_kind(Kind::Float) * f64::from(-margin)
        + f64::from(margin))
    .view([k, -1]);
    let rows = b.obs.chunks(d as usize);
    let demo: Vec<f32> = b
        .demonstration
        .iter()
        .zip(rows)
        .zip(&b.action)
        .map(|((&x, row), &a)| {
            let shown = x && online.shield().is_none_or(|s| s.allowed(row, a as usize));
            f32::from(u8::from(shown))
        })
        .collect();
    let lifted = match online.shield() {
        Some(s) => s.mask(&obs, &(&q + l)),
        None => &q + l,
    };
    let gap = lifted.amax([1].as_slice(), false) - q.gather(1, &action, false).squeeze_dim(1);
    (gap * Tensor::from_slice(&demo)).sum(Kind::Float) * f64::from(weight / k as f32)
}

/// The parts of one critic's gradient step that the host computes: its shape, the
/// instant filter on the target's argmax, the large-margin loss and the TD loss.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TdRule {
    pub n_actions: usize,
    pub obs_dim: usize,
    pub shield: Option<Shield>,
    pub margin: Option<(f32, f32)>,
    pub loss: Loss,
}

/// One critic's Q-values copied to the host, `[k, A]` each.
pub(crate) struct QValues<'a> {
    /// The online critic on `s'` (picks the target's action).
    pub next_online: &'a [f32],
    /// The target critic on `s'` (values it).
    pub next_target: &'a [f32],
    /// The online critic on `s`.
    pub taken: &'a [f32],
}

/// Targets, TD errors `δ = y − Q(s, a)`, the IS-weighted loss `mean(w·ℓ(δ))`
/// (eq. 21: the weight multiplies the per-sample loss, never w²) and its derivative
/// with respect to every Q-value into `dq`; `|δ|` into `td_abs`. `step` is the number
/// of gradient steps taken, for the error of a non-finite value.
pub(crate) fn td_and_slopes(
    rule: &TdRule,
    b: &Batch,
    qv: &QValues,
    step: u64,
    dq: &mut Vec<f32>,
    td_abs: &mut Vec<f32>,
) -> Result<LearnStats, Diverged> {
    let k = b.index.len();
    let (n_a, d, shield) = (rule.n_actions, rule.obs_dim, rule.shield);
    let (online_next, target_next, q) = (qv.next_online, qv.next_target, qv.taken);
    dq.clear();
    dq.resize(k * n_a, 0.0);
    td_abs.clear();
    let (mut loss, mut sum_q, mut sum_td) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..k {
        let row = i * n_a..(i + 1) * n_a;
        let y = ddqn_target(
            &online_next[row.clone()],
            &target_next[row],
            shield.map(|s| (s, &b.next_obs[i * d..(i + 1) * d])),
            b.reward[i],
            b.discount[i],
        );
        let at = i * n_a + b.action[i] as usize;
        let td = y - q[at];
        let (l, slope) = loss_and_slope(rule.loss, -td);
        dq[at] = b.weight[i] * slope / k as f32;
        loss += (b.weight[i] * l) as f64;
        sum_q += q[at] as f64;
        sum_td += td.abs() as f64;
        td_abs.push(td.abs());
        let a_e = b.action[i] as usize;
        let obs = &b.obs[i * d..(i + 1) * d];
        let shown = b.demonstration[i] && shield.is_none_or(|s| s.allowed(obs, a_e));
        if let Some((margin, lambda)) = rule.margin.filter(|_| shown) {
            let lifted = |a: usize| q[i * n_a + a] + if a == a_e { 0.0 } else { margin };
            let best = (0..n_a)
                .filter(|&a| shield.is_none_or(|s| s.allowed(obs, a)))
                .reduce(|m, a| if lifted(a) > lifted(m) { a } else { m })
                .expect("the demonstrated maneuver is allowed");
            if best != a_e {
                dq[i * n_a + best] += lambda / k as f32;
                dq[at] -= lambda / k as f32;
                loss += (lambda * (lifted(best) - q[at])) as f64;
            }
        }
    }
    let stats = LearnStats {
        loss: (loss / k as f64) as f32,
        mean_abs_td: (sum_td / k as f64) as f32,
        mean_q: (sum_q / k as f64) as f32,
    };
    if !stats.mean_q.is_finite() || !stats.loss.is_finite() {
        let (what, value) = if stats.mean_q.is_finite() {
            ("loss", stats.loss)
        } else {
            ("Q-value", stats.mean_q)
        };
        return Err(Diverged {
            what,
            value,
            step: step + 1,
        });
    }
    Ok(stats)
}

impl Learner {
    /// Builds both critics from the run seed and an Adam optimiser at `agent.lr`.
    pub fn new(cfg: &Config, n_actions: usize) -> Result<Learner, ConfigError> {
        let a = &cfg.agent;
        let dev = device(a)?;
        crate::runtime::configure_torch(a.threads);
        let obs_dim = crate::sim::task::Task::from_config(cfg).obs_dim();
        // torch's generator is global: hold a lock from seeding to the last draw so
        // learners built on other threads cannot interleave (reproducible init).
        let (online, mut target) = {
            let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
            tch::manual_seed(derived_seed(cfg.seed, Domain::Agent));
            (
                Critic::new(obs_dim, &a.hidden, n_actions, a.dueling, dev)
                    .with_shield(Shield::of(cfg)),
                Critic::new(obs_dim, &a.hidden, n_actions, a.dueling, dev),
            )
        };
        target.vs.copy(&online.vs).expect("same shapes");
        target.freeze();
        let opt = Adam::new(online.flat(), a.lr)
            .map_err(|e| ConfigError(format!("cannot build Adam: {e}")))?;
        Ok(Learner {
            pair: PairedCritics::like(&online),
            online,
            target,
            opt,
            cfg: a.clone(),
            margin: margin_loss_of(cfg),
            grad_steps: 0,
            rng: stream_rng(cfg.seed, Domain::Agent, 0),
            buf: Buffers::default(),
        })
    }

    /// Rebuilds a learner from its saved state under `cfg` (the config that saved it).
    pub fn restore(cfg: &Config, n_actions: usize, s: &LearnerState) -> anyhow::Result<Learner> {
        let mut l = Learner::new(cfg, n_actions)?;
        l.online.load_named(&s.online)?;
        l.target.load_named(&s.target)?;
        if let Some(adam) = &s.adam {
            l.opt.restore(adam)?;
        }
        l.grad_steps = s.counters.grad_steps;
        l.rng = s.counters.rng.clone();
        Ok(l)
    }

    /// A copy of everything the learner owns.
    pub fn state(&self) -> LearnerState {
        LearnerState {
            online: self.online.named_copy(),
            target: self.target.named_copy(),
            adam: self.opt.state(),
            counters: LearnerCounters {
                grad_steps: self.grad_steps,
                rng: self.rng.clone(),
            },
        }
    }

    /// The online critic: the policy being learned.
    pub fn online(&self) -> &Critic {
        &self.online
    }

    /// The online critic, to act with (a [`crate::policy::Policy`] takes `&mut`).
    pub fn online_mut(&mut self) -> &mut Critic {
        &mut self.online
    }

    /// Gradient steps taken so far.
    pub fn grad_steps(&self) -> u64 {
        self.grad_steps
    }

    /// Learning rate of gradient step `step` (0-based): linear from `lr` to `lr_end`
    /// over `lr_decay_steps`, then held.
    pub fn learning_rate(&self, step: u64) -> f64 {
        learning_rate(&self.cfg, step)
    }

    /// ε of the linear schedule after `env_steps` environment steps.
    pub fn epsilon(&self, env_steps: u64) -> f64 {
        epsilon(&self.cfg, env_steps)
    }

    /// ε-greedy actions for `n` encoded observations: one batched forward pass,
    /// skipped when every env explores; with a shield, both choices are among the
    /// maneuvers it allows.
    pub fn act(&mut self, obs: &[f32], n: usize, eps: f64, actions: &mut [usize]) {
        let explore = &mut self.buf.explore;
        explore.clear();
        explore.extend((0..n).map(|_| self.rng.gen::<f64>() < eps));
        if explore.iter().any(|&e| !e) {
            self.online.greedy(obs, n, actions);
        }
        let d = self.online.obs_dim();
        for (i, (a, &e)) in actions.iter_mut().zip(explore.iter()).enumerate() {
            if e {
                *a = match self.online.shield() {
                    Some(s) => s.random(&obs[i * d..(i + 1) * d], &mut self.rng),
                    None => self.rng.gen_range(0..self.online.n_actions()),
                };
            }
        }
    }

    /// One gradient step on a sampled batch; writes `|δ|` per sample into `td_abs`
    /// for the priority update.
    ///
    /// At minibatch sizes every torch op costs microseconds of dispatch, whatever its
    /// size, so the step is built from as few ops as possible: the targets, TD errors
    /// and ∂loss/∂Q (eq. 19–21) are computed on the host from two small copies, and
    /// autograd back-propagates that ∂loss/∂Q through the critic, via
    /// `sum(Q ⊙ ∂loss/∂Q)` whose gradient is the loss's. A non-finite Q-value or TD
    /// error stops before the weights are touched.
    pub fn learn(&mut self, b: &Batch, td_abs: &mut Vec<f32>) -> anyhow::Result<LearnStats> {
        let k = b.index.len();
        let n_a = self.online.n_actions();
        let dev = self.online.vs.device();
        let (k64, d) = (k as i64, self.online.obs_dim() as i64);
        self.stage(b);
        let states = Tensor::from_slice(&self.buf.states).to_device(dev);
        let obs = states.narrow(0, 0, k64 * d).view([k64, d]);
        let next = states.narrow(0, k64 * d, 2 * k64 * d).view([2, k64, d]);

        self.pair.load(&self.online, &self.target);
        let q_next = self.pair.forward(&next);
        copy_out(&q_next, &mut self.buf.q_next);
        let q = self.online.forward_train(&obs);
        copy_out(&q, &mut self.buf.q);

        let stats = self.td_and_slopes(b, td_abs)?;
        let dq = Tensor::from_slice(&self.buf.dq)
            .view([k64, n_a as i64])
            .to_device(dev);
        self.opt.zero_grad()?;
        if self.cfg.lr_decay_steps > 0 {
            self.opt.set_lr(self.learning_rate(self.grad_steps));
        }
        (&q * &dq).sum(Kind::Float).backward();
        if let Some(c) = self.cfg.grad_clip {
            self.online.clip_grad_norm(c);
        }
        self.opt.step()?;
        self.grad_steps += 1;
        self.update_target();
        Ok(stats)
    }

    /// Targets, TD errors, the loss and its slopes ([`td_and_slopes`]) from the copied
    /// Q-values into `buf.dq`.
    fn td_and_slopes(&mut self, b: &Batch, td_abs: &mut Vec<f32>) -> Result<LearnStats, Diverged> {
        let k = b.index.len();
        let rule = self.rule();
        let Buffers { q_next, q, dq, .. } = &mut self.buf;
        let (online_next, target_next) = q_next.split_at(k * rule.n_actions);
        let q_values = QValues {
            next_online: online_next,
            next_target: target_next,
            taken: q,
        };
        td_and_slopes(&rule, b, &q_values, self.grad_steps, dq, td_abs)
    }

    /// What the host-side step needs to know of the learner.
    pub(crate) fn rule(&self) -> TdRule {
        TdRule {
            n_actions: self.online.n_actions(),
            obs_dim: self.online.obs_dim(),
            shield: self.online.shield(),
            margin: self.margin,
            loss: self.cfg.loss,
        }
    }

    /// Copies the batch's states into the staging buffer as `[s; s'; s']`.
    fn stage(&mut self, b: &Batch) {
        let s = &mut self.buf.states;
        s.clear();
        s.extend_from_slice(&b.obs);
        s.extend_from_slice(&b.next_obs);
        s.extend_from_slice(&b.next_obs);
    }

    /// Hard copy every C gradient steps, or a soft τ-update after every step.
    fn update_target(&mut self) {
        match self.cfg.tau {
            Some(tau) => tch::no_grad(|| {
                let src = self.online.vs.variables();
                for (name, mut t) in self.target.vs.variables() {
                    let o = &src[&name];
                    t.copy_(&(o * tau + &t * (1.0 - tau)));
                }
            }),
            None => {
                if self
                    .grad_steps
                    .is_multiple_of(self.cfg.target_update_every as u64)
                {
                    self.sync_target();
                }
            }
        }
    }

    /// θ⁻ ← θ.
    pub fn sync_target(&mut self) {
        self.target.vs.copy(&self.online.vs).expect("same shapes");
    }
}

/// A linear schedule from `start` to `end` over `span` (> 0) steps, then held.
/// Learning rate of gradient step `step` (0-based): linear from `lr` to `lr_end` over
/// `lr_decay_steps`, then held.
pub fn learning_rate(a: &AgentConfig, step: u64) -> f64 {
    if a.lr_decay_steps == 0 {
        return a.lr;
    }
    linear(a.lr, a.lr_end, step, a.lr_decay_steps)
}

/// ε of the linear schedule after `env_steps` environment steps.
pub fn epsilon(a: &AgentConfig, env_steps: u64) -> f64 {
    if a.eps_decay_steps == 0 {
        return a.eps_end;
    }
    linear(a.eps_start, a.eps_end, env_steps, a.eps_decay_steps)
}

fn linear(start: f64, end: f64, t: u64, span: usize) -> f64 {
    let f = (t as f64 / span as f64).min(1.0);
    start + f * (end - start)
}

/// Copies a float tensor's values into a reused host buffer (a read: no autograd node,
/// even for a tensor that requires grad).
pub(crate) fn copy_out(t: &Tensor, dst: &mut Vec<f32>) {
    let n = t.numel();
    dst.resize(n, 0.0);
    t.to_device(Device::Cpu).copy_data(dst, n);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ddqn_target_matches_hand_computation() {
        // PyTorch, for reference:
        //   qo = torch.tensor([[1., 3., 2.], [0., -1., 5.]]); qt = torch.tensor([[10., 20., 30.], [4., 5., 6.]])
        //   a = qo.argmax(1, keepdim=True)            # [[1], [2]]
        //   y = r + 0.9 * (1 - d) * qt.gather(1, a).squeeze(1)
        //   r = [0.5, 1.0], d = [0., 1.]  ->  y = [0.5 + 0.9*20, 1.0] = [18.5, 1.0]
        let y0 = ddqn_target(&[1.0, 3.0, 2.0], &[10.0, 20.0, 30.0], None, 0.5, 0.9);
        let y1 = ddqn_target(&[0.0, -1.0, 5.0], &[4.0, 5.0, 6.0], None, 1.0, 0.0);
        assert!(
            (y0 - 18.5).abs() < 1e-6 && (y1 - 1.0).abs() < 1e-6,
            "{y0} {y1}"
        );
    }

    /// A batch with varied states, actions, rewards, terminations and weights.
    fn varied_batch(k: usize) -> Batch {
        let f = |i: usize, s: f32| ((i as f32 + 1.0) * s).sin();
        Batch {
            index: (0..k).collect(),
            obs: (0..k * 3).map(|i| f(i, 0.37)).collect(),
            action: (0..k).map(|i| (i * 7 % 5) as i64).collect(),
            reward: (0..k).map(|i| f(i, 1.3) * 2.0).collect(),
            next_obs: (0..k * 3).map(|i| f(i, 0.91)).collect(),
            // Terminal (0), one-step (γ) and three-step (γ³) discounts.
            discount: (0..k).map(|i| [0.0, 0.99, 0.970299][i % 3]).collect(),
            weight: (0..k).map(|i| 0.2 + (i % 3) as f32 * 0.4).collect(),
            demonstration: (0..k).map(|i| i % 4 == 1).collect(),
        }
    }

    /// The gradient of [`ddqn_loss`] (plus [`margin_loss`] when the learner has one)
    /// by autograd, w.r.t. the online net's weights.
    fn reference_grad(l: &Learner, b: &Batch) -> Tensor {
        let mut loss = ddqn_loss(&l.online, &l.target, b, l.cfg.loss);
        if let Some((m, w)) = l.margin {
            loss += margin_loss(&l.online, b, m, w);
        }
        let flat = &l.online.vs.trainable_variables()[0];
        Tensor::run_backward(&[loss], &[flat], false, false).remove(0)
    }

    /// One [`Learner::learn`] step leaves the gradient [`reference_grad`] computes, and
    /// it is not zero.
    fn assert_fast_path_is_autograd(l: &mut Learner, b: &Batch, what: &str) {
        let want = reference_grad(l, b);
        let mut td = vec![];
        l.learn(b, &mut td).unwrap();
        let got = l.online.vs.trainable_variables()[0].grad();
        let err = (&got - &want).abs().max().double_value(&[]);
        let scale = want.abs().max().double_value(&[]);
        assert!(
            scale > 1e-3 && err < 1e-5 * scale.max(1.0),
            "{what}: {err} of {scale}"
        );
    }

    #[test]
    fn gradient_equals_autograd_of_the_written_out_loss() {
        for (loss, demonstrations) in [(Loss::Mse, false), (Loss::Huber, false), (Loss::Mse, true)]
        {
            let mut c = cfg();
            if demonstrations {
                // A margin as large as the Q spread, so some demonstrated actions are
                // already the lifted maximum and some are not.
                c.replay.demonstrations.policy = Some("pursuit".into());
                c.replay.demonstrations.margin = 0.05;
                c.replay.demonstrations.margin_weight = 2.0;
            }
            c.agent.lr = 0.0; // Adam moves nothing: the gradient is of these weights
            c.agent.grad_clip = None;
            c.agent.loss = loss;
            c.agent.target_update_every = 1000;
            let mut l = Learner::new(&c, 5).unwrap();
            // Make the target differ from the online net.
            tch::no_grad(|| {
                let mut v = l.target.vs.variables();
                let t = v.get_mut("flat").unwrap();
                let _ = t.g_mul_scalar_(-0.7);
            });
            let b = varied_batch(32);
            if demonstrations {
                // The margin is on, it is not zero, and the batch has demonstration rows
                // where the demonstrated action is the lifted maximum and rows where not.
                assert_eq!(l.margin, Some((0.05, 2.0)));
                assert!(margin_loss(&l.online, &b, 0.05, 2.0).double_value(&[]) > 0.0);
                let obs = Tensor::from_slice(&b.obs).view([32, 3]);
                let q = Vec::<f32>::try_from(l.online.forward(&obs).flatten(0, 1)).unwrap();
                let is_best = |i: usize| {
                    let a_e = b.action[i] as usize;
                    (0..5).all(|a| a == a_e || q[i * 5 + a_e] >= q[i * 5 + a] + 0.05)
                };
                let demo: Vec<usize> = (0..32).filter(|&i| b.demonstration[i]).collect();
                assert!(demo.iter().any(|&i| is_best(i)) && demo.iter().any(|&i| !is_best(i)));
            }
            assert_fast_path_is_autograd(
                &mut l,
                &b,
                &format!("{loss:?}, demonstrations {demonstrations}"),
            );
        }
    }

    /// With the wall shield the fast path's host-side argmax over the allowed
    /// maneuvers gives the gradient of the written-out loss, whose target's argmax
    /// runs through the shield's tensor mask; and the shield changes that argmax.
    #[test]
    fn the_shielded_gradient_equals_autograd_of_the_written_out_loss() {
        let mut c = cfg();
        c.observation.encoding = crate::config::Encoding::Area;
        c.observation.maneuver_margins_m = Some(1000.0);
        c.filter.walls = crate::config::WallTest::Instant;
        // Demonstrations with the margin loss: rows whose demonstrated maneuver the
        // shield forbids teach nothing, the others' max is over the allowed ones.
        c.replay.demonstrations.policy = Some("pursuit".into());
        c.replay.demonstrations.margin = 0.05;
        c.replay.demonstrations.margin_weight = 2.0;
        c.validate().unwrap();
        c.agent.lr = 0.0; // Adam moves nothing: the gradient is of these weights
        c.agent.grad_clip = None;
        let task = crate::sim::task::Task::from_config(&c);
        let (d, n_a, at) = (
            task.obs_dim(),
            task.maneuvers.len(),
            task.observer.margins_at(),
        );
        let mut l = Learner::new(&c, n_a).unwrap();
        tch::no_grad(|| {
            let mut v = l.target.vs.variables();
            let _ = v.get_mut("flat").unwrap().g_mul_scalar_(-0.7);
        });
        let k = 32;
        let f = |i: usize, s: f32| ((i as f32 + 1.0) * s).sin();
        let mut b = varied_batch(k);
        b.obs = (0..k * d).map(|i| f(i, 0.37)).collect();
        b.next_obs = (0..k * d).map(|i| f(i, 0.91)).collect();
        // Every fifth next state allows nothing (so the shield lets all through).
        for i in (0..k).step_by(5) {
            b.next_obs[i * d + at..i * d + at + n_a].fill(-0.5);
        }
        let next = Tensor::from_slice(&b.next_obs).view([k as i64, d as i64]);
        let mut plain = Critic::new(d, &c.agent.hidden, n_a, false, Device::Cpu);
        plain.vs.copy(&l.online.vs).unwrap();
        let (shielded, unshielded): (Vec<i64>, Vec<i64>) = (
            Vec::try_from(l.online.forward(&next).argmax(1, false)).unwrap(),
            Vec::try_from(plain.forward(&next).argmax(1, false)).unwrap(),
        );
        assert!(shielded != unshielded, "the shield changes some argmax");
        let shield = l.online.shield().unwrap();
        let forbidden_demo = |i: usize| {
            b.demonstration[i] && !shield.allowed(&b.obs[i * d..(i + 1) * d], b.action[i] as usize)
        };
        let demos = (0..k).filter(|&i| b.demonstration[i]);
        assert!(demos.clone().any(forbidden_demo) && !demos.clone().all(forbidden_demo));
        assert_fast_path_is_autograd(&mut l, &b, "shielded");
    }

    fn cfg() -> Config {
        let mut c = Config::default();
        c.agent.hidden = vec![16, 16];
        c.agent.batch_size = 4;
        c
    }

    fn batch(k: usize) -> Batch {
        Batch {
            index: (0..k).collect(),
            obs: vec![0.1; k * 3],
            action: vec![0; k],
            reward: vec![1.0; k],
            next_obs: vec![0.2; k * 3],
            discount: vec![0.0; k],
            weight: vec![1.0; k],
            demonstration: vec![false; k],
        }
    }

    #[test]
    fn target_network_changes_only_on_its_schedule() {
        let mut c = cfg();
        c.agent.target_update_every = 3;
        let mut l = Learner::new(&c, 5).unwrap();
        let probe = [0.3f32, -0.2, 0.9];
        let t0 = l.target.q_values(&probe);
        let mut td = vec![];
        for step in 1..=6 {
            l.learn(&batch(4), &mut td).unwrap();
            let t = l.target.q_values(&probe);
            let o = l.online.q_values(&probe);
            if step % 3 == 0 {
                assert_eq!(t, o, "copied at step {step}");
            } else if step < 3 {
                assert_eq!(t, t0, "unchanged at step {step}");
            } else {
                assert_ne!(t, o, "stale between copies at step {step}");
            }
        }
    }

    #[test]
    fn soft_update_moves_the_target_part_way() {
        let mut c = cfg();
        c.agent.tau = Some(0.5);
        let mut l = Learner::new(&c, 5).unwrap();
        let mut td = vec![];
        // Make θ⁻ differ from θ, then check θ⁻ ← τ·θ + (1 − τ)·θ⁻ after one step.
        tch::no_grad(|| {
            let _ = l.target.flat().shallow_clone().g_mul_scalar_(-0.5);
        });
        let old_target = l.target.flat().copy();
        l.learn(&batch(4), &mut td).unwrap();
        let want = l.online.flat() * 0.5 + &old_target * 0.5;
        let err = (l.target.flat() - &want).abs().max().double_value(&[]);
        assert!(err < 1e-7, "soft update off by {err}");
        assert!(!l.target.flat().equal(l.online.flat()));
        assert!(!l.target.flat().equal(&old_target));
    }

    #[test]
    fn epsilon_schedule_is_linear_and_zero_is_allowed() {
        let mut c = cfg();
        c.agent.eps_start = 1.0;
        c.agent.eps_end = 0.1;
        c.agent.eps_decay_steps = 100;
        let l = Learner::new(&c, 5).unwrap();
        assert_eq!(l.epsilon(0), 1.0);
        assert!((l.epsilon(50) - 0.55).abs() < 1e-12);
        assert!((l.epsilon(1000) - 0.1).abs() < 1e-12);
        c.agent.eps_start = 0.0;
        c.agent.eps_end = 0.0;
        let mut l = Learner::new(&c, 5).unwrap();
        let mut a = [0usize; 3];
        l.act(&[0.1; 9], 3, 0.0, &mut a);
        let mut g = [0usize; 3];
        l.online.greedy(&[0.1; 9], 3, &mut g);
        assert_eq!(a, g);
    }

    #[test]
    fn missing_cuda_is_a_clear_error() {
        if tch::Cuda::is_available() {
            return;
        }
        let mut c = cfg();
        c.agent.device = "cuda".into();
        let e = Learner::new(&c, 5).err().unwrap();
        assert!(e.0.contains("agent.device"), "{}", e.0);
    }

    #[test]
    fn learning_rate_decays_linearly_then_holds() {
        let mut c = cfg();
        c.agent.lr = 1e-3;
        c.agent.lr_end = 1e-4;
        c.agent.lr_decay_steps = 100;
        let l = Learner::new(&c, 5).unwrap();
        assert_eq!(l.learning_rate(0), 1e-3);
        assert!((l.learning_rate(50) - 5.5e-4).abs() < 1e-15);
        assert!((l.learning_rate(100) - 1e-4).abs() < 1e-15);
        assert!((l.learning_rate(10_000) - 1e-4).abs() < 1e-15);
        // The schedule reaches the optimiser: a step at a smaller rate moves less.
        let step_size = |decay: usize| {
            let mut c = cfg();
            c.agent.lr_end = 1e-5;
            c.agent.lr_decay_steps = decay;
            c.agent.grad_clip = None;
            let mut l = Learner::new(&c, 5).unwrap();
            let mut td = vec![];
            l.grad_steps = 1_000_000; // far past the decay: rate lr_end (or lr if none)
            let before = l.online.flat().copy();
            l.learn(&batch(4), &mut td).unwrap();
            (l.online.flat() - before).abs().max().double_value(&[])
        };
        let (constant, decayed) = (step_size(0), step_size(10));
        assert!(decayed < constant / 10.0, "{decayed} vs {constant}");
    }
}
