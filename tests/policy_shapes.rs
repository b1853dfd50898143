//! Policies and checkpoints that do not fit, and a learner that diverges.

mod common;
use common::{stderr, tiny_config, uavroute};
use uavroute::agent::critic::Critic;
use uavroute::io::checkpoint::{self, Checkpoint};
use uavroute::io::export::{export, sidecar_path, ScriptPolicy};
use uavroute::training::train::{train, TrainOptions};

fn trained(dir: &std::path::Path) -> std::path::PathBuf {
    let mut cfg = tiny_config();
    cfg.training.episodes = 5;
    let out = dir.join("run");
    train(
        &cfg,
        &TrainOptions {
            out: out.clone(),
            resume: false,
            force: false,
            progress: false,
            progress_json: None,
        },
    )
    .unwrap();
    out
}

#[test]
fn exported_policy_with_the_wrong_action_count_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let run = trained(d.path());
    let policy = d.path().join("policy.pt");
    export(&run.join("best.pt"), &policy).unwrap();
    assert!(ScriptPolicy::load(&policy).is_ok());
    let side = sidecar_path(&policy);
    let text = std::fs::read_to_string(&side).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["actions"].as_array_mut().unwrap().pop();
    std::fs::write(&side, v.to_string()).unwrap();
    let e = ScriptPolicy::load(&policy).err().unwrap().to_string();
    assert!(e.contains("wrong action count"), "{e}");
    let o = uavroute(&[
        "eval",
        "--policy",
        policy.to_str().unwrap(),
        "--episodes",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    std::fs::remove_file(&side).unwrap();
    let e = ScriptPolicy::load(&policy).err().unwrap().to_string();
    assert!(e.contains("sidecar"), "{e}");
}

#[test]
fn weights_that_do_not_fit_the_config_are_named() {
    let d = tempfile::tempdir().unwrap();
    let run = trained(d.path());
    let ck = checkpoint::load(&run.join("best.pt")).unwrap();
    let other = Critic::new(3, &[8, 8], 5, false, tch::Device::Cpu);
    let bad = d.path().join("bad.pt");
    checkpoint::save_policy(&bad, ck.config(), &Default::default(), &other).unwrap();
    let e = checkpoint::load_critic(&bad).err().unwrap().to_string();
    assert!(e.contains("bad.pt"), "{e}");
    let e = format!("{:#}", checkpoint::load_critic(&bad).err().unwrap());
    assert!(e.contains("l0.weight") && e.contains("shape"), "{e}");
}

#[test]
fn divergence_stops_with_the_step_and_keeps_the_checkpoint() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    // Terminal rewards of ±1e38 square to infinity in the loss at the first terminal sampled.
    let o = uavroute(&[
        "train",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "reward.success=1e38",
        "--set",
        "reward.failure=-1e38",
        "--set",
        "env.area_size=5000",
        "--set",
        "env.d_min=400",
        "--set",
        "env.num_envs=4",
        "--set",
        "agent.warmup_steps=3000",
        "--set",
        "training.checkpoint_every=1",
        "--set",
        "training.heldout_every=0",
        "--set",
        "training.episodes=100000",
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("non-finite") && e.contains("gradient step"),
        "{e}"
    );
    assert!(e.contains("checkpoint.pt"), "{e}");
    // Episodes finish during the 3000 warm-up steps, so checkpoints exist before the
    // first gradient step; the last one must be intact and older than the divergence.
    {
        let Checkpoint::Full(ck) = checkpoint::load(&out.join("checkpoint.pt")).unwrap() else {
            panic!("checkpoint.pt must be a full checkpoint")
        };
        let step: u64 = e
            .split("gradient step ")
            .nth(1)
            .unwrap()
            .split(':')
            .next()
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert!(
            ck.learner.counters.grad_steps < step,
            "checkpoint predates the divergence"
        );
    }
}
