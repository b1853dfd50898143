//! torch's Adam (libtorch's `torch::optim::Adam`, the optimiser SPEC §6 names) over the
//! critic's flat parameter, with its state readable and writable so that checkpoints
//! hold it (SPEC §8) and a resumed run continues bit for bit.
//!
//! tch wraps the same C++ optimiser but hides its state; this wrapper calls a small C++
//! shim (`ffi/adam_state.cpp`, compiled by `build.rs` against the same libtorch) that
//! owns a `torch::optim::Adam` and reads or installs its `AdamParamState`. The update
//! itself is libtorch's code, unchanged: the test below checks it bit for bit against
//! tch's `nn::Adam`.

use std::ffi::{c_char, CStr};
use tch::Tensor;

#[repr(C)]
struct RawAdam {
    _private: [u8; 0],
}

// The shim's entry points; tensors are tch's handles (`at::Tensor*`).
extern "C" {
    fn uavroute_adam_new(
        param: *const torch_sys::C_tensor,
        lr: f64,
        beta1: f64,
        beta2: f64,
        eps: f64,
        err: *mut *mut c_char,
    ) -> *mut RawAdam;
    fn uavroute_adam_free(opt: *mut RawAdam);
    fn uavroute_message_free(msg: *mut c_char);
    fn uavroute_adam_step(opt: *mut RawAdam) -> *mut c_char;
    fn uavroute_adam_zero_grad(opt: *mut RawAdam) -> *mut c_char;
    fn uavroute_adam_set_lr(opt: *mut RawAdam, lr: f64);
    fn uavroute_adam_get(
        opt: *mut RawAdam,
        exp_avg: *mut *mut torch_sys::C_tensor,
        exp_avg_sq: *mut *mut torch_sys::C_tensor,
        step: *mut i64,
    ) -> i32;
    fn uavroute_adam_set(
        opt: *mut RawAdam,
        exp_avg: *const torch_sys::C_tensor,
        exp_avg_sq: *const torch_sys::C_tensor,
        step: i64,
    ) -> *mut c_char;
}

/// A libtorch error raised inside the optimiser.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("torch Adam: {0}")]
pub struct AdamError(pub String);

/// Takes ownership of a message from the shim; `Ok` for a null pointer.
fn check(msg: *mut c_char) -> Result<(), AdamError> {
    if msg.is_null() {
        return Ok(());
    }
    // SAFETY: the shim returns a NUL-terminated malloc'ed string that we free once.
    let text = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    unsafe { uavroute_message_free(msg) };
    Err(AdamError(text))
}

/// Adam's per-parameter state: the step count and both moment estimates.
#[derive(Debug)]
pub struct AdamState {
    pub step: i64,
    /// First moment `m` (torch's `exp_avg`), shaped like the parameter.
    pub exp_avg: Tensor,
    /// Second moment `v` (torch's `exp_avg_sq`), shaped like the parameter.
    pub exp_avg_sq: Tensor,
}

/// torch's Adam (β = (0.9, 0.999), ε = 1e-8, no weight decay: torch's defaults) on one
/// parameter tensor.
pub struct Adam {
    raw: *mut RawAdam,
    /// Shape of the parameter, to check restored moments.
    shape: Vec<i64>,
}

// SAFETY: the optimiser is used from one thread at a time (it is owned by the learner);
// libtorch's optimiser has no thread affinity.
unsafe impl Send for Adam {}

impl std::fmt::Debug for Adam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Adam({:?})", self.shape)
    }
}

impl Drop for Adam {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `uavroute_adam_new` and is freed once.
        unsafe { uavroute_adam_free(self.raw) }
    }
}

impl Adam {
    /// Adam at learning rate `lr` over `param` (which must require grad).
    pub fn new(param: &Tensor, lr: f64) -> Result<Adam, AdamError> {
        let mut err = std::ptr::null_mut();
        // SAFETY: `param` is a live tch tensor; the shim copies the handle.
        let raw = unsafe { uavroute_adam_new(param.as_ptr(), lr, 0.9, 0.999, 1e-8, &mut err) };
        if raw.is_null() {
            check(err)?;
            return Err(AdamError("optimizer not created".into()));
        }
        Ok(Adam {
            raw,
            shape: param.size(),
        })
    }

    /// Zeroes the parameter's gradient.
    pub fn zero_grad(&mut self) -> Result<(), AdamError> {
        // SAFETY: `raw` is live for `self`'s lifetime.
        check(unsafe { uavroute_adam_zero_grad(self.raw) })
    }

    /// One Adam update from the parameter's current gradient.
    pub fn step(&mut self) -> Result<(), AdamError> {
        // SAFETY: as above.
        check(unsafe { uavroute_adam_step(self.raw) })
    }

    /// Sets the learning rate of later steps (schedules).
    pub fn set_lr(&mut self, lr: f64) {
        // SAFETY: as above.
        unsafe { uavroute_adam_set_lr(self.raw, lr) }
    }

    /// A copy of the state, or `None` before the first step.
    pub fn state(&self) -> Option<AdamState> {
        let (mut m, mut v, mut step) = (std::ptr::null_mut(), std::ptr::null_mut(), 0i64);
        // SAFETY: on success the shim hands over two new tensors, owned by tch from here.
        unsafe {
            if uavroute_adam_get(self.raw, &mut m, &mut v, &mut step) == 0 {
                return None;
            }
            Some(AdamState {
                step,
                exp_avg: Tensor::from_ptr(m),
                exp_avg_sq: Tensor::from_ptr(v),
            })
        }
    }

    /// Installs a saved state (moments copied), checking their shapes.
    pub fn restore(&mut self, s: &AdamState) -> Result<(), AdamError> {
        for (name, t) in [("exp_avg", &s.exp_avg), ("exp_avg_sq", &s.exp_avg_sq)] {
            if t.size() != self.shape {
                return Err(AdamError(format!(
                    "saved {name} has shape {:?}, the parameter {:?}",
                    t.size(),
                    self.shape
                )));
            }
        }
        if s.step < 1 {
            return Err(AdamError(format!("saved step count {} is not ≥ 1", s.step)));
        }
        // SAFETY: both tensors are live; the shim clones them.
        check(unsafe {
            uavroute_adam_set(self.raw, s.exp_avg.as_ptr(), s.exp_avg_sq.as_ptr(), s.step)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{nn, nn::OptimizerConfig, Device, Kind};

    /// A parameter with fixed values (no global RNG: tests run in parallel).
    fn setup(seed: i64) -> (nn::VarStore, Tensor) {
        let vs = nn::VarStore::new(Device::Cpu);
        let p = vs.root().zeros("p", &[1031]);
        let init = (Tensor::arange(1031, (Kind::Float, Device::Cpu)) * (0.7 + seed as f64)).cos();
        tch::no_grad(|| p.shallow_clone().copy_(&init));
        (vs, p)
    }

    fn loss(p: &Tensor, k: i64) -> Tensor {
        // Different gradients every step, some tiny (second-moment decay paths).
        let w = Tensor::arange(p.size()[0], (Kind::Float, Device::Cpu)) * (0.37 * k as f64);
        (p * w.sin()).sum(Kind::Float) + (p * p).sum(Kind::Float) * 1e-4
    }

    #[test]
    fn bit_identical_to_tch_adam_step_by_step() {
        let (vs_a, pa) = setup(3);
        let (_vs_b, pb) = setup(3);
        let mut tch_adam = nn::Adam::default().build(&vs_a, 1e-2).unwrap();
        let mut ours = Adam::new(&pb, 1e-2).unwrap();
        for k in 0..200 {
            tch_adam.zero_grad();
            loss(&pa, k).backward();
            tch_adam.step();
            ours.zero_grad().unwrap();
            loss(&pb, k).backward();
            ours.step().unwrap();
            assert!(pa.equal(&pb), "parameters differ after step {k}");
        }
    }

    #[test]
    fn restored_state_continues_bit_for_bit() {
        let (_a, pa) = setup(5);
        let mut first = Adam::new(&pa, 3e-3).unwrap();
        assert!(first.state().is_none(), "no state before the first step");
        for k in 0..50 {
            first.zero_grad().unwrap();
            loss(&pa, k).backward();
            first.step().unwrap();
        }
        let saved = first.state().unwrap();
        assert_eq!(saved.step, 50);
        // Two optimisers on copies of the parameter: one given the saved state, one
        // starting with fresh moments (what a resume without optimiser state does).
        let (_b, pb) = setup(6);
        let (_c, pc) = setup(7);
        tch::no_grad(|| {
            pb.shallow_clone().copy_(&pa);
            pc.shallow_clone().copy_(&pa);
        });
        let mut restored = Adam::new(&pb, 3e-3).unwrap();
        restored.restore(&saved).unwrap();
        let mut fresh = Adam::new(&pc, 3e-3).unwrap();
        for k in 50..120 {
            for (opt, p) in [(&mut first, &pa), (&mut restored, &pb), (&mut fresh, &pc)] {
                opt.zero_grad().unwrap();
                loss(p, k).backward();
                opt.step().unwrap();
            }
            assert!(pa.equal(&pb), "restored optimiser diverged at step {k}");
        }
        assert!(!pa.equal(&pc), "fresh moments must change the trajectory");
        assert_eq!(restored.state().unwrap().step, 120);
    }

    #[test]
    fn wrong_shape_is_refused() {
        let (_a, p) = setup(1);
        let mut opt = Adam::new(&p, 1e-3).unwrap();
        let bad = AdamState {
            step: 3,
            exp_avg: Tensor::zeros([7], (Kind::Float, Device::Cpu)),
            exp_avg_sq: Tensor::zeros([7], (Kind::Float, Device::Cpu)),
        };
        let e = opt.restore(&bad).unwrap_err();
        assert!(e.0.contains("exp_avg"), "{e}");
    }
}
