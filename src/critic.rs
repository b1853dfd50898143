//! The critic Q(s, ·; θ): an MLP on the encoded observation (paper Fig. 6, Table IV:
//! 3 → 20 → 40 → 40 → 40 → 5, ReLU), hidden widths from config.

use crate::env::{EnvBatch, OBS_DIM};
use crate::policy::Policy;
use tch::{nn, nn::Module, Device, Kind, Tensor};

/// An MLP critic with stable variable names `l0.weight`, `l0.bias`, … `lN.bias`.
#[derive(Debug)]
pub struct Critic {
    pub vs: nn::VarStore,
    layers: Vec<nn::Linear>,
    /// Output width: the number of maneuvers.
    pub n_actions: usize,
}

impl Critic {
    /// A freshly initialised critic (torch's default Linear init from the global seed).
    pub fn new(hidden: &[usize], n_actions: usize, device: Device) -> Critic {
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let mut layers = vec![];
        let mut width = OBS_DIM as i64;
        for (i, &h) in hidden.iter().chain([n_actions].iter()).enumerate() {
            let l = nn::linear(&root / format!("l{i}"), width, h as i64, Default::default());
            layers.push(l);
            width = h as i64;
        }
        Critic {
            vs,
            layers,
            n_actions,
        }
    }

    /// Q-values of a batch.
    ///
    /// # Shapes
    /// `obs: [B, 3]` (encoded) → `[B, n_actions]`.
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        let last = self.layers.len() - 1;
        let mut x = obs.shallow_clone();
        for (i, l) in self.layers.iter().enumerate() {
            x = l.forward(&x);
            if i < last {
                x = x.relu();
            }
        }
        x
    }

    /// Greedy actions for `n` encoded observations in a flat slice, one forward pass.
    pub fn greedy(&self, obs: &[f32], n: usize, actions: &mut [usize]) {
        let q = tch::no_grad(|| {
            let x = Tensor::from_slice(obs)
                .view([n as i64, OBS_DIM as i64])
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
        let n = (obs.len() / OBS_DIM) as i64;
        let q = tch::no_grad(|| {
            let x = Tensor::from_slice(obs)
                .view([n, OBS_DIM as i64])
                .to_device(self.vs.device());
            self.forward(&x).to_kind(Kind::Float).to_device(Device::Cpu)
        });
        Vec::try_from(q.flatten(0, -1)).expect("float tensor")
    }
}

/// A critic acts greedily: no hidden exploration in evaluation.
impl Policy for Critic {
    fn act(&mut self, batch: &EnvBatch, actions: &mut [usize]) -> anyhow::Result<()> {
        self.greedy(&batch.obs, batch.len(), actions);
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
        let c = Critic::new(&[20, 40, 40, 40], 5, Device::Cpu);
        let q = c.forward(&Tensor::zeros([7, 3], (Kind::Float, Device::Cpu)));
        assert_eq!(q.size(), [7, 5]);
        let mut names: Vec<String> = c.vs.variables().into_keys().collect();
        names.sort();
        assert_eq!(names.len(), 10);
        assert_eq!(names[0], "l0.bias");
        assert_eq!(c.vs.variables()["l0.weight"].size(), [20, 3]);
        assert_eq!(c.vs.variables()["l4.weight"].size(), [5, 40]);
    }

    #[test]
    fn greedy_is_the_argmax_and_works_for_one_state() {
        tch::manual_seed(1);
        let c = Critic::new(&[8], 5, Device::Cpu);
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
}
