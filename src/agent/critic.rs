//! The critic Q(s, ·; θ): an MLP on the encoded observation (paper Fig. 6, Table IV:
//! 3 → 20 → 40 → 40 → 40 → 5, ReLU), hidden widths from config.
//!
//! All weights and biases live in one flat parameter tensor. At these sizes per-op
//! dispatch, not arithmetic, is the cost: with one parameter, torch's Adam, gradient
//! clipping and target copies are a handful of ops instead of a handful per tensor.
//! Weights are stored `[in, out]`, so a layer is one `addmm` with no transpose; the
//! training forward splits the flat tensor once (one backward node that concatenates
//! the gradients), inference uses fixed views. [`PairedCritics`] evaluates the online and
//! the target critic as one batched pass (the Double-DQN target needs both on `s'`).

use crate::agent::shield::Shield;
use crate::policy::Policy;
use crate::sim::observation::Observations;
use tch::{nn, Device, Kind, Tensor};

/// One linear layer as views into the flat parameter.
#[derive(Debug)]
pub(crate) struct Layer {
    weight: Tensor,
    bias: Tensor,
}

/// Weight `[in, out]` and bias `[out]` views of every layer, in order.
fn views(flat: &Tensor, shapes: &[(i64, i64)]) -> Vec<Layer> {
    let sizes: Vec<i64> = shapes.iter().flat_map(|&(i, o)| [i * o, o]).collect();
    let parts = flat.split_with_sizes(&sizes, 0);
    shapes
        .iter()
        .zip(parts.chunks(2))
        .map(|(&(i, o), p)| Layer {
            weight: p[0].view([i, o]),
            bias: p[1].shallow_clone(),
        })
        .collect()
}

/// `(in, out)` of every layer: the hidden widths, then `out` outputs.
pub(crate) fn layer_shapes(obs_dim: usize, hidden: &[usize], out: usize) -> Vec<(i64, i64)> {
    let mut shapes = vec![];
    let mut width = obs_dim as i64;
    for &h in hidden.iter().chain([out].iter()) {
        shapes.push((width, h as i64));
        width = h as i64;
    }
    shapes
}

/// Weight `[N, in, out]` and bias `[N, 1, out]` views of every layer of `N` networks
/// whose flat parameters are the rows of `flat: [N, P]`.
pub(crate) fn stacked_views(flat: &Tensor, shapes: &[(i64, i64)]) -> Vec<Layer> {
    let n = flat.size()[0];
    let mut offset = 0;
    let mut layers = vec![];
    for &(i, o) in shapes {
        let w = flat.narrow(1, offset, i * o).view([n, i, o]);
        let b = flat.narrow(1, offset + i * o, o).view([n, 1, o]);
        offset += i * o + o;
        layers.push(Layer { weight: w, bias: b });
    }
    layers
}

/// `relu(x·W + b)` through the layers, without the activation after the last.
fn mlp(obs: &Tensor, layers: &[Layer], dueling: bool) -> Tensor {
    let last = layers.len() - 1;
    let mut x = obs.shallow_clone();
    for (i, l) in layers.iter().enumerate() {
        x = l.bias.addmm(&x, &l.weight);
        if i < last {
            x = x.relu();
        }
    }
    head(x, dueling)
}

/// The dueling head (Wang et al. 2016): the last layer gives `[V, A_1 … A_n]` and
/// `Q = V + A − mean(A)`. Here values grow with the distance (≈ D/(v·Ts) under the
/// centered shaping) while the advantages that decide an action are a few tenths:
/// a separate V stream lets the advantages be learned at their own scale.
fn head(x: Tensor, dueling: bool) -> Tensor {
    if !dueling {
        return x;
    }
    let n = x.size()[x.dim() - 1] - 1;
    let v = x.narrow(-1, 0, 1);
    let a = x.narrow(-1, 1, n);
    let mean = a.mean_dim(-1, true, Kind::Float);
    v + a - mean
}

/// `relu(x·W + b)` for a stack of networks at once: `x: [N, B, in]`, `W: [N, in, out]`,
/// `b: [N, 1, out]`, one `baddbmm` per layer.
pub(crate) fn mlp_stacked(x: &Tensor, layers: &[Layer], dueling: bool) -> Tensor {
    let last = layers.len() - 1;
    let mut x = x.shallow_clone();
    for (i, l) in layers.iter().enumerate() {
        x = l.bias.baddbmm(&x, &l.weight, 1.0, 1.0);
        if i < last {
            x = x.relu();
        }
    }
    head(x, dueling)
}

/// An MLP critic whose parameters are one flat tensor `flat` in its VarStore.
#[derive(Debug)]
pub struct Critic {
    /// The parameters; the learner (same module tree) steps and copies them.
    pub(crate) vs: nn::VarStore,
    flat: Tensor,
    layers: Vec<Layer>,
    /// `(in, out)` of every layer, in order.
    shapes: Vec<(i64, i64)>,
    /// Input width: the encoded observation.
    obs_dim: usize,
    /// Output width: the number of maneuvers.
    n_actions: usize,
    /// Dueling head: the last layer has `n_actions + 1` outputs, `[V, A…]`.
    dueling: bool,
    /// The instant wall filter on training's greedy choice (`filter.walls: instant`).
    shield: Option<Shield>,
}

impl Critic {
    /// Input width: the encoded observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Output width: the number of maneuvers.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// A freshly initialised critic: torch's default Linear init
    /// (weights and biases uniform in ±1/√fan_in) from torch's global generator.
    pub fn new(
        obs_dim: usize,
        hidden: &[usize],
        n_actions: usize,
        dueling: bool,
        device: Device,
    ) -> Critic {
        let mut c = Critic::zeros(obs_dim, hidden, n_actions, dueling, device);
        tch::no_grad(|| {
            for (l, &(i, _)) in views(&c.flat, &c.shapes).iter_mut().zip(&c.shapes) {
                let bound = 1.0 / (i as f64).sqrt();
                let _ = l.weight.uniform_(-bound, bound);
                let _ = l.bias.uniform_(-bound, bound);
            }
        });
        c.refresh_views();
        c
    }

    /// New fixed views after an in-place write of the flat parameter: autograd refuses
    /// views made without gradients before such a write.
    fn refresh_views(&mut self) {
        self.layers = tch::no_grad(|| views(&self.flat, &self.shapes));
    }

    /// A critic of the given shape with every parameter 0 (no draw from torch's
    /// generator): the container that saved or stacked weights are copied into.
    pub fn zeros(
        obs_dim: usize,
        hidden: &[usize],
        n_actions: usize,
        dueling: bool,
        device: Device,
    ) -> Critic {
        let vs = nn::VarStore::new(device);
        let shapes = layer_shapes(obs_dim, hidden, n_actions + usize::from(dueling));
        let total: i64 = shapes.iter().map(|(i, o)| i * o + o).sum();
        let flat = vs.root().var("flat", &[total], nn::Init::Const(0.0));
        let layers = tch::no_grad(|| views(&flat, &shapes));
        Critic {
            vs,
            flat,
            layers,
            shapes,
            obs_dim,
            n_actions,
            dueling,
            shield: None,
        }
    }

    /// The critic with `shield` on its greedy choice ([`Critic::forward`]).
    pub fn with_shield(mut self, shield: Option<Shield>) -> Critic {
        self.shield = shield;
        self
    }

    /// The wall shield on its greedy choice, if any.
    pub fn shield(&self) -> Option<Shield> {
        self.shield
    }

    /// Named views of every weight and bias (`l0.weight`, `l0.bias`, …), weights in
    /// torch's `[out, in]` Linear layout: the names and shapes in checkpoints and in
    /// Python's `state_dict()`. Copying into them writes the parameters.
    pub fn named_params(&self) -> Vec<(String, Tensor)> {
        tch::no_grad(|| {
            let mut v = vec![];
            for (k, l) in self.layers.iter().enumerate() {
                v.push((format!("l{k}.weight"), l.weight.tr()));
                v.push((format!("l{k}.bias"), l.bias.shallow_clone()));
            }
            v
        })
    }

    /// The flat parameter (what the optimiser updates).
    pub fn flat(&self) -> &Tensor {
        &self.flat
    }

    /// Overwrites the flat parameter with `values` (same length).
    pub(crate) fn set_flat(&mut self, values: &Tensor) {
        tch::no_grad(|| {
            self.flat.copy_(values);
        });
        self.refresh_views();
    }

    /// Detached CPU copies of [`Critic::named_params`] (what checkpoints store).
    pub fn named_copy(&self) -> Vec<(String, Tensor)> {
        self.named_params()
            .into_iter()
            .map(|(n, t)| (n, t.detach().to_device(Device::Cpu).contiguous()))
            .collect()
    }

    /// Writes saved weights (names and shapes as [`Critic::named_params`]) into the
    /// parameters; every variable must be there with its shape.
    pub fn load_named(&mut self, saved: &[(String, Tensor)]) -> anyhow::Result<()> {
        tch::no_grad(|| {
            for (name, mut var) in self.named_params() {
                let t = saved
                    .iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, t)| t)
                    .ok_or_else(|| anyhow::anyhow!("saved weights lack '{name}'"))?;
                if t.size() != var.size() {
                    anyhow::bail!(
                        "saved '{name}' has shape {:?}, the critic expects {:?}: the config's agent.hidden or observation.encoding differs from the weights'",
                        t.size(),
                        var.size()
                    );
                }
                var.copy_(&t.to_device(var.device()));
            }
            Ok(())
        })
    }

    /// Stops gradients (for tracing an export, and for the target network).
    pub fn freeze(&mut self) {
        self.vs.freeze();
    }

    /// Q-values of a batch, without gradients (acting, targets); with training's instant
    /// filter, the forbidden maneuvers' at [`crate::agent::shield::SHIELDED_Q`].
    ///
    /// # Shapes
    /// `obs: [B, 3]` (encoded) → `[B, n_actions]`.
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        // The fixed views were made without gradients; they are used only so.
        tch::no_grad(|| {
            let q = mlp(obs, &self.layers, self.dueling);
            match self.shield {
                Some(s) => s.mask(obs, &q),
                None => q,
            }
        })
    }

    /// Q-values of a batch with gradients into the flat parameter (learning).
    ///
    /// # Shapes
    /// `obs: [B, 3]` (encoded) → `[B, n_actions]`.
    pub fn forward_train(&self, obs: &Tensor) -> Tensor {
        mlp(obs, &views(&self.flat, &self.shapes), self.dueling)
    }

    /// Scales the gradient to L2 norm `max` when it is longer (torch's
    /// `clip_grad_norm_`, one parameter: one norm instead of one per tensor).
    pub fn clip_grad_norm(&self, max: f64) {
        tch::no_grad(|| {
            let mut g = self.flat.grad();
            let norm = g.norm().double_value(&[]);
            let coef = max / (norm + 1e-6);
            if coef < 1.0 {
                let _ = g.g_mul_scalar_(coef);
            }
        })
    }

    /// Greedy actions for `n` encoded observations in a flat slice, one forward pass.
    pub fn greedy(&self, obs: &[f32], n: usize, actions: &mut [usize]) {
        let q = tch::no_grad(|| {
            let x = Tensor::from_slice(obs)
                .view([n as i64, self.obs_dim as i64])
                .to_device(self.vs.device());
            self.forward(&x).argmax(1, false).to_device(Device::Cpu)
        });
        let a: Vec<i64> = Vec::try_from(&q).expect("argmax is int64");
        for (dst, src) in actions.iter_mut().zip(a) {
            *dst = src as usize;
        }
    }

    /// Q-values for flat encoded observations, as f32 rows (tests, reports).
    pub fn q_values(&self, obs: &[f32]) -> Vec<f32> {
        let n = (obs.len() / self.obs_dim) as i64;
        let q = tch::no_grad(|| {
            let x = Tensor::from_slice(obs)
                .view([n, self.obs_dim as i64])
                .to_device(self.vs.device());
            self.forward(&x).to_kind(Kind::Float).to_device(Device::Cpu)
        });
        Vec::try_from(q.flatten(0, -1)).expect("float tensor")
    }
}

/// Copies of the online and target parameters stacked `[2, P]`, so that both
/// critics run on the same states as one batched pass without gradients: half the
/// ops of two forwards and no concatenation of their outputs (at k = 64, 25 µs
/// against 30 µs; a `baddbmm` costs more per call than an `addmm`).
#[derive(Debug)]
pub struct PairedCritics {
    flat: Tensor,
    layers: Vec<Layer>,
    dueling: bool,
}

impl PairedCritics {
    /// An (unfilled) stack shaped like `critic`.
    pub fn like(critic: &Critic) -> PairedCritics {
        tch::no_grad(|| {
            let total = critic.flat.size()[0];
            let flat = Tensor::zeros([2, total], (Kind::Float, critic.vs.device()));
            let layers = stacked_views(&flat, &critic.shapes);
            PairedCritics {
                flat,
                layers,
                dueling: critic.dueling,
            }
        })
    }

    /// Loads the current parameters of both critics (one copy op).
    pub fn load(&mut self, online: &Critic, target: &Critic) {
        tch::no_grad(|| {
            let _ = Tensor::stack_out(&self.flat, &[&online.flat, &target.flat], 0);
        });
    }

    /// Q-values of both critics on the same states, without gradients.
    ///
    /// # Shapes
    /// `obs: [2, B, 3]` (the states twice) → `[2, B, n_actions]`: online, then target.
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        tch::no_grad(|| mlp_stacked(obs, &self.layers, self.dueling))
    }
}

impl Critic {
    /// Refuses observations of another encoding than the critic's.
    fn check_width(&self, obs: &Observations) -> anyhow::Result<()> {
        if obs.dim != self.obs_dim {
            anyhow::bail!(
                "the critic reads {} encoded inputs, the environment gives {}: evaluate it on its own run's observation.encoding",
                self.obs_dim,
                obs.dim
            );
        }
        Ok(())
    }
}

/// Rows of aligned blocks of [`ROW_BLOCK`] envs that hold a live env, and the last
/// `n % ROW_BLOCK` rows: what an evaluation's forward needs once most of its
/// episodes have ended (a default held-out evaluation of 500 episodes runs to 1000
/// decisions for its slowest few; 0.125 s a round, 0.038 s so). Whole blocks, not
/// single rows, because MKL's GEMM rounds a row by where it falls: a row of an
/// aligned block of 8 gets the same bits wherever the block is, a row of the ragged
/// end others (`a_rows_q_values_depend_only_on_its_aligned_block`, one thread), so the
/// decisions are the bits of the full batch. On CUDA the full batch is kept: cuBLAS
/// may choose its kernels by the row count.
fn live_rows(active: &[bool]) -> Vec<usize> {
    let n = active.len();
    let ragged = n - n % ROW_BLOCK;
    let mut rows = Vec::with_capacity(n);
    for block in (0..ragged).step_by(ROW_BLOCK) {
        if active[block..block + ROW_BLOCK].iter().any(|&a| a) {
            rows.extend(block..block + ROW_BLOCK);
        }
    }
    rows.extend(ragged..n);
    rows
}

/// GEMM's row blocking on this project's CPUs (see [`live_rows`]).
const ROW_BLOCK: usize = 8;

/// A critic acts greedily: no hidden exploration in evaluation.
impl Policy for Critic {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.check_width(obs)?;
        if obs.active.iter().all(|&a| a) || self.vs.device() != Device::Cpu {
            self.greedy(obs.encoded, obs.n, actions);
            return Ok(());
        }
        let rows = live_rows(obs.active);
        let d = obs.dim;
        let mut x = Vec::with_capacity(rows.len() * d);
        for &i in &rows {
            x.extend_from_slice(&obs.encoded[i * d..(i + 1) * d]);
        }
        let mut chosen = vec![0; rows.len()];
        if !rows.is_empty() {
            self.greedy(&x, rows.len(), &mut chosen);
        }
        actions.fill(0);
        for (&i, a) in rows.iter().zip(chosen) {
            actions[i] = a;
        }
        Ok(())
    }

    fn name(&self) -> String {
        "critic".into()
    }
}

/// The critic's Q-values are the scores a safety filter chooses among
/// (`crate::filter`; evaluation flies a checkpoint so).
impl crate::filter::Scorer for Critic {
    fn scores(&mut self, obs: &Observations, out: &mut [f64]) -> anyhow::Result<()> {
        self.check_width(obs)?;
        for (dst, src) in out
            .iter_mut()
            .zip(self.q_values(&obs.encoded[..obs.n * obs.dim]))
        {
            *dst = f64::from(src);
        }
        Ok(())
    }

    fn name(&self) -> String {
        "critic".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_names_follow_the_config() {
        tch::manual_seed(0);
        let c = Critic::new(3, &[20, 40, 40, 40], 5, false, Device::Cpu);
        let q = c.forward(&Tensor::zeros([7, 3], (Kind::Float, Device::Cpu)));
        assert_eq!(q.size(), [7, 5]);
        let p = c.named_params();
        assert_eq!(p.len(), 10);
        assert_eq!(p[0].0, "l0.weight");
        assert_eq!(p[0].1.size(), [20, 3]);
        assert_eq!(p[9].0, "l4.bias");
        assert_eq!(p[8].1.size(), [5, 40]);
        let total: i64 = p.iter().map(|(_, t)| t.numel() as i64).sum();
        assert_eq!(c.vs.variables()["flat"].size(), [total]);
        // Default Linear init: first layer within ±1/√3, last within ±1/√40.
        let w0: f64 = p[0].1.abs().max().double_value(&[]);
        assert!(w0 <= 1.0 / 3f64.sqrt() && w0 > 0.3);
    }

    #[test]
    fn pair_matches_both_critics() {
        tch::manual_seed(2);
        let online = Critic::new(3, &[20, 40], 5, false, Device::Cpu);
        let target = Critic::new(3, &[20, 40], 5, false, Device::Cpu);
        let mut pair = PairedCritics::like(&online);
        pair.load(&online, &target);
        let obs: Vec<f32> = (0..12).map(|i| (i as f32 * 0.7).sin()).collect();
        let x = Tensor::from_slice(&obs).view([4, 3]);
        let q = pair.forward(&x.unsqueeze(0).expand([2, 4, 3], false));
        let pairs = [(0, online.forward(&x)), (1, target.forward(&x))];
        for (row, want) in pairs {
            let diff = (q.get(row) - want).abs().max().double_value(&[]);
            assert!(diff < 1e-6, "row {row}: {diff}");
        }
    }

    #[test]
    fn greedy_is_the_argmax_and_works_for_one_state() {
        tch::manual_seed(1);
        let c = Critic::new(3, &[8], 5, false, Device::Cpu);
        let obs = [0.1f32, 0.2, 0.3, 0.5, -0.5, 0.9];
        let q = c.q_values(&obs);
        let mut a = [9usize; 2];
        c.greedy(&obs, 2, &mut a);
        for (row, &act) in a.iter().enumerate() {
            let r = &q[row * 5..row * 5 + 5];
            let best = (0..5).max_by(|&i, &j| r[i].total_cmp(&r[j])).unwrap();
            assert_eq!(act, best);
        }
        let mut one = [9usize];
        c.greedy(&obs[..3], 1, &mut one);
        assert_eq!(one[0], a[0]);
    }

    #[test]
    fn a_rows_q_values_depend_only_on_its_aligned_block() {
        // What lets `act` forward only the blocks of live envs, and a seed batch act
        // as its runs alone: dropping aligned blocks of 8 rows (the ragged end kept)
        // leaves every other row's bits (a lone row, or one shifted by less than a
        // block, got other bits here).
        for hidden in [vec![64, 64], vec![256, 256]] {
            tch::manual_seed(3);
            let c = Critic::new(3, &hidden, 5, false, Device::Cpu);
            for n in [16usize, 500, 1000, 1003] {
                let obs: Vec<f32> = (0..3 * n).map(|i| (i as f32 * 0.37).sin()).collect();
                let all = c.q_values(&obs);
                let mut active = vec![false; n];
                for i in [0, 9, n / 2, n - 1] {
                    active[i] = true;
                }
                let rows = live_rows(&active);
                let x: Vec<f32> = rows
                    .iter()
                    .flat_map(|&i| obs[3 * i..3 * i + 3].to_vec())
                    .collect();
                let some = c.q_values(&x);
                for (k, &i) in rows.iter().enumerate() {
                    assert_eq!(
                        some[5 * k..5 * k + 5],
                        all[5 * i..5 * i + 5],
                        "{hidden:?}, n {n}, row {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn live_rows_are_the_live_blocks_and_the_ragged_end() {
        let mut active = vec![false; 21];
        active[9] = true;
        assert_eq!(
            live_rows(&active),
            [8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
        );
        assert_eq!(live_rows(&[false; 16]), Vec::<usize>::new());
    }

    #[test]
    fn dueling_head_is_value_plus_centred_advantage() {
        let c = Critic::new(3, &[8], 5, true, Device::Cpu);
        let x = Tensor::from_slice(&[0.3f32, -0.2, 0.9, 0.1, 0.5, -0.7]).view([2, 3]);
        let q = c.forward(&x);
        assert_eq!(q.size(), [2, 5]);
        // The last layer's raw outputs [V, A1..A5], by hand from the named weights.
        let p = c.named_params();
        let h = (x.matmul(&p[0].1.tr()) + &p[1].1).relu();
        let raw = h.matmul(&p[2].1.tr()) + &p[3].1;
        assert_eq!(raw.size(), [2, 6]);
        let v = raw.narrow(1, 0, 1);
        let a = raw.narrow(1, 1, 5);
        let want = &v + &a - a.mean_dim(1, true, Kind::Float);
        let err = (&q - &want).abs().max().double_value(&[]);
        assert!(err < 1e-6, "{err}");
        // The advantages are centred: the mean Q over actions is V.
        let mean_err = (q.mean_dim(1, true, Kind::Float) - &v)
            .abs()
            .max()
            .double_value(&[]);
        assert!(mean_err < 1e-6);
    }
}
