//! The PER-DDQN learner (SPEC §6, paper eq. 17–21, Table II): online and target
//! critics, Double-DQN targets, the importance-weighted loss, torch's Adam,
//! target-network updates and ε-greedy action selection.

use crate::config::{AgentConfig, Config, ConfigError, Loss};
use crate::critic::Critic;
use crate::env::OBS_DIM;
use crate::replay::Batch;
use crate::seeding::{derived_seed, stream_rng, Domain};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use tch::{nn, nn::OptimizerConfig, Device, Kind, Reduction, Tensor};

/// Serialises seeding and initialisation of torch's global generator.
static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Training stopped on a number that is not finite.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("non-finite {what} ({value}) at gradient step {step}: the learner diverged; lower agent.lr, set agent.grad_clip or agent.loss: huber")]
pub struct Diverged {
    pub what: &'static str,
    pub value: f32,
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
    pub online: Critic,
    pub target: Critic,
    opt: nn::Optimizer,
    cfg: AgentConfig,
    /// Gradient steps taken so far (drives the hard target-copy schedule).
    pub grad_steps: u64,
    /// ε-greedy draws.
    pub rng: ChaCha8Rng,
    /// Flat staging buffers reused between steps: `[2k, 3]` states and `[3, k]` scalars.
    states: Vec<f32>,
    scalars: Vec<f32>,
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

/// Double-DQN target (SPEC §6, eq. 19–20):
/// `y = r + γ·(1 − done)·Q(s', argmax_a Q(s', a; θ); θ⁻)`.
///
/// # Shapes
/// `q_next_online, q_next_target: [k, A]`, `reward, done: [k]` → `[k]`.
pub fn ddqn_target(
    q_next_online: &Tensor,
    q_next_target: &Tensor,
    reward: &Tensor,
    done: &Tensor,
    gamma: f64,
) -> Tensor {
    let a_star = q_next_online.argmax(1, true);
    let q_next = q_next_target.gather(1, &a_star, false).squeeze_dim(1);
    reward + (1.0 - done) * q_next * gamma
}

impl Learner {
    /// Builds both critics from the run seed and an Adam optimiser at `agent.lr`.
    pub fn new(cfg: &Config, n_actions: usize) -> Result<Learner, ConfigError> {
        let a = &cfg.agent;
        let dev = device(a)?;
        tch::set_num_threads(a.threads as i32);
        // torch's generator is global: hold a lock from seeding to the last draw so
        // learners built on other threads cannot interleave (reproducible init).
        let (online, mut target) = {
            let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
            tch::manual_seed(derived_seed(cfg.seed, Domain::Agent));
            (
                Critic::new(&a.hidden, n_actions, dev),
                Critic::new(&a.hidden, n_actions, dev),
            )
        };
        target.vs.copy(&online.vs).expect("same shapes");
        target.freeze();
        let opt = nn::Adam::default()
            .build(&online.vs, a.lr)
            .map_err(|e| ConfigError(format!("cannot build Adam: {e}")))?;
        Ok(Learner {
            online,
            target,
            opt,
            cfg: a.clone(),
            grad_steps: 0,
            rng: stream_rng(cfg.seed, Domain::Agent, 0),
            states: vec![],
            scalars: vec![],
        })
    }

    /// ε of the linear schedule after `env_steps` environment steps.
    pub fn epsilon(&self, env_steps: u64) -> f64 {
        let a = &self.cfg;
        if a.eps_decay_steps == 0 {
            return a.eps_end;
        }
        let f = (env_steps as f64 / a.eps_decay_steps as f64).min(1.0);
        a.eps_start + f * (a.eps_end - a.eps_start)
    }

    /// ε-greedy actions for `n` encoded observations: one batched forward pass,
    /// skipped when every env explores.
    pub fn act(&mut self, obs: &[f32], n: usize, eps: f64, actions: &mut [usize]) {
        let explore: Vec<bool> = (0..n).map(|_| self.rng.gen::<f64>() < eps).collect();
        if explore.iter().any(|&e| !e) {
            self.online.greedy(obs, n, actions);
        }
        for (a, &e) in actions.iter_mut().zip(&explore) {
            if e {
                *a = self.rng.gen_range(0..self.online.n_actions);
            }
        }
    }

    /// One gradient step on a sampled batch; writes `|δ|` per sample into `td_abs`
    /// for the priority update.
    pub fn learn(&mut self, b: &Batch, td_abs: &mut Vec<f32>) -> Result<LearnStats, Diverged> {
        let k = b.index.len();
        let dev = self.online.vs.device();
        self.stage(b);
        let states = Tensor::from_slice(&self.states)
            .view([2 * k as i64, OBS_DIM as i64])
            .to_device(dev);
        let scalars = Tensor::from_slice(&self.scalars)
            .view([3, k as i64])
            .to_device(dev);
        let (reward, done, weight) = (scalars.get(0), scalars.get(1), scalars.get(2));
        let action = Tensor::from_slice(&b.action).to_device(dev).unsqueeze(1);

        // The online net sees s with gradients; s' only without (Double DQN's argmax),
        // so the backward pass runs over k rows, not 2k.
        let obs = states.narrow(0, 0, k as i64);
        let next = states.narrow(0, k as i64, k as i64);
        let q_sa = self
            .online
            .forward_train(&obs)
            .gather(1, &action, false)
            .squeeze_dim(1);
        let y = tch::no_grad(|| {
            let q_next_online = self.online.forward(&next);
            ddqn_target(
                &q_next_online,
                &self.target.forward(&next),
                &reward,
                &done,
                self.cfg.gamma,
            )
        });
        let td = tch::no_grad(|| &y - &q_sa);
        // IS weight times the per-sample loss, then the mean (eq. 21): never w². For the
        // squared error, mean(w·(y − q)²) = mse(√w·q, √w·y): two autograd nodes.
        let loss = match self.cfg.loss {
            Loss::Mse => {
                let sw = weight.sqrt();
                (&q_sa * &sw).mse_loss(&(&y * &sw), Reduction::Mean)
            }
            Loss::Huber => (q_sa.huber_loss(&y, Reduction::None, 1.0) * &weight).mean(Kind::Float),
        };
        self.opt.zero_grad();
        loss.backward();
        if let Some(c) = self.cfg.grad_clip {
            self.opt.clip_grad_norm(c);
        }
        self.opt.step();
        self.grad_steps += 1;
        self.update_target();

        let out = tch::no_grad(|| {
            Tensor::cat(
                &[
                    td.detach().abs(),
                    loss.detach().view([1]),
                    q_sa.detach().mean(Kind::Float).view([1]),
                ],
                0,
            )
            .to_device(Device::Cpu)
        });
        let v: Vec<f32> = Vec::try_from(&out).expect("float tensor");
        td_abs.clear();
        td_abs.extend_from_slice(&v[..k]);
        let stats = LearnStats {
            loss: v[k],
            mean_abs_td: td_abs.iter().sum::<f32>() / k as f32,
            mean_q: v[k + 1],
        };
        if !stats.loss.is_finite() || !stats.mean_q.is_finite() {
            let (what, value) = if stats.loss.is_finite() {
                ("Q-value", stats.mean_q)
            } else {
                ("loss", stats.loss)
            };
            return Err(Diverged {
                what,
                value,
                step: self.grad_steps,
            });
        }
        Ok(stats)
    }

    /// Copies the batch into the staging buffers: states `[s; s']`, scalars
    /// `[r; done; w]`, where done folds in time-outs only without bootstrapping.
    fn stage(&mut self, b: &Batch) {
        self.states.clear();
        self.states.extend_from_slice(&b.obs);
        self.states.extend_from_slice(&b.next_obs);
        self.scalars.clear();
        self.scalars.extend_from_slice(&b.reward);
        let bootstrap = self.cfg.time_limit_bootstrap;
        self.scalars
            .extend(b.terminated.iter().zip(&b.truncated).map(|(&t, &tr)| {
                if bootstrap {
                    t
                } else {
                    t.max(tr)
                }
            }));
        self.scalars.extend_from_slice(&b.weight);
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

    /// Re-creates Adam (fresh moments) at the configured rate: used on resume,
    /// since tch exposes no way to save torch's Adam state.
    pub fn reset_optimizer(&mut self) {
        self.opt = nn::Adam::default()
            .build(&self.online.vs, self.cfg.lr)
            .expect("Adam builds on an existing VarStore");
    }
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
        let qo = Tensor::from_slice(&[1.0f32, 3.0, 2.0, 0.0, -1.0, 5.0]).view([2, 3]);
        let qt = Tensor::from_slice(&[10.0f32, 20.0, 30.0, 4.0, 5.0, 6.0]).view([2, 3]);
        let r = Tensor::from_slice(&[0.5f32, 1.0]);
        let d = Tensor::from_slice(&[0.0f32, 1.0]);
        let y: Vec<f32> = Vec::try_from(ddqn_target(&qo, &qt, &r, &d, 0.9)).unwrap();
        assert!(
            (y[0] - 18.5).abs() < 1e-6 && (y[1] - 1.0).abs() < 1e-6,
            "{y:?}"
        );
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
            terminated: vec![1.0; k],
            truncated: vec![0.0; k],
            weight: vec![1.0; k],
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
        let before: Vec<f32> = l.target.q_values(&[0.1, 0.1, 0.1]);
        l.learn(&batch(4), &mut td).unwrap();
        let after = l.target.q_values(&[0.1, 0.1, 0.1]);
        let online = l.online.q_values(&[0.1, 0.1, 0.1]);
        assert_ne!(before, after);
        assert_ne!(after, online);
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
}
