//! Training end to end on a tiny budget: outputs, checkpoint round trip, resume,
//! reproducibility, and refusal to mix runs.

mod common;
use common::tiny_config;
use std::path::Path;
use uavroute::export::critic_from_checkpoint;
use uavroute::training::checkpoint;
use uavroute::training::train::{train, TrainOptions};

fn opts(out: &Path) -> TrainOptions {
    TrainOptions {
        out: out.to_path_buf(),
        resume: false,
        force: false,
        progress: false,
    }
}

fn probe() -> Vec<f32> {
    (0..30).map(|i| (i as f32 * 0.37).sin()).collect()
}

#[test]
fn a_run_writes_its_outputs_and_checkpoint_round_trips() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let cfg = tiny_config();
    let s = train(&cfg, &opts(&out)).unwrap();
    assert_eq!(s.episodes, 30);
    assert!(s.grad_steps > 0);
    for f in [
        "config.yaml",
        "checkpoint.pt",
        "best.pt",
        "episodes.csv",
        "learner.csv",
        "heldout.csv",
        "summary.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(std::fs::read_dir(out.join("tb")).unwrap().count() >= 1);
    let written = uavroute::Config::load(&out.join("config.yaml"), &[]).unwrap();
    assert_eq!(written, cfg);

    // Save -> load gives the same Q-values and replay contents.
    let ck = checkpoint::load(&out.join("checkpoint.pt")).unwrap();
    let (critic, _) = critic_from_checkpoint(&out.join("checkpoint.pt")).unwrap();
    let replay = ck.restore_replay(&cfg.replay).unwrap();
    assert_eq!(
        replay.len(),
        s.env_steps.min(cfg.replay.capacity as u64) as usize
    );
    let again = critic_from_checkpoint(&out.join("checkpoint.pt"))
        .unwrap()
        .0;
    assert_eq!(critic.q_values(&probe()), again.q_values(&probe()));
    let path2 = d.path().join("copy.pt");
    let meta = ck.meta.clone();
    let target = critic_from_checkpoint(&out.join("checkpoint.pt"))
        .unwrap()
        .0;
    checkpoint::save_full(&path2, &critic, &target, &replay, &meta).unwrap();
    let ck2 = checkpoint::load(&path2).unwrap();
    let r2 = ck2.restore_replay(&cfg.replay).unwrap();
    assert_eq!(r2.data, replay.data);
    assert_eq!(r2.leaves(), replay.leaves());
    assert_eq!(r2.meta, replay.meta);
}

#[test]
fn same_config_and_seed_give_the_same_run() {
    let d = tempfile::tempdir().unwrap();
    let cfg = tiny_config();
    train(&cfg, &opts(&d.path().join("a"))).unwrap();
    train(&cfg, &opts(&d.path().join("b"))).unwrap();
    let returns = |p: &str| -> Vec<String> {
        std::fs::read_to_string(d.path().join(p).join("episodes.csv"))
            .unwrap()
            .lines()
            .map(|l| l.split(',').take(5).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(returns("a"), returns("b"));
    let qa = critic_from_checkpoint(&d.path().join("a/checkpoint.pt"))
        .unwrap()
        .0
        .q_values(&probe());
    let qb = critic_from_checkpoint(&d.path().join("b/checkpoint.pt"))
        .unwrap()
        .0
        .q_values(&probe());
    assert_eq!(qa, qb, "bit-identical weights");
    let mut other = cfg.clone();
    other.seed = 2;
    train(&other, &opts(&d.path().join("c"))).unwrap();
    assert_ne!(returns("a"), returns("c"));
}

#[test]
fn an_interrupted_run_resumes_to_the_same_counters() {
    let d = tempfile::tempdir().unwrap();
    let full_cfg = tiny_config();
    let full = train(&full_cfg, &opts(&d.path().join("full"))).unwrap();

    let mut half_cfg = full_cfg.clone();
    half_cfg.training.episodes = 10;
    let out = d.path().join("resumed");
    train(&half_cfg, &opts(&out)).unwrap();
    let mut o = opts(&out);
    o.resume = true;
    let resumed = train(&full_cfg, &o).unwrap();
    assert_eq!(resumed.episodes, full.episodes);
    let rows = std::fs::read_to_string(out.join("episodes.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 30, "each episode logged once");
    // Fresh Adam moments on resume: a comparable, not identical, policy.
    let ck = checkpoint::load(&out.join("checkpoint.pt")).unwrap();
    assert_eq!(ck.meta.progress.episodes, 30);
    assert!(resumed.grad_steps > 0);
}

#[test]
fn an_occupied_folder_is_refused_without_force_or_resume() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let mut cfg = tiny_config();
    cfg.training.episodes = 5;
    cfg.training.eval_every = 0;
    train(&cfg, &opts(&out)).unwrap();
    let before = std::fs::read(out.join("checkpoint.pt")).unwrap();
    let e = train(&cfg, &opts(&out)).unwrap_err();
    assert!(e.to_string().contains("--resume"), "{e}");
    assert_eq!(
        std::fs::read(out.join("checkpoint.pt")).unwrap(),
        before,
        "nothing overwritten"
    );
    let mut o = opts(&out);
    o.force = true;
    train(&cfg, &o).unwrap();
    let e = train(
        &cfg,
        &TrainOptions {
            resume: true,
            ..opts(&d.path().join("empty"))
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("no checkpoint.pt"), "{e}");
}

#[test]
fn truncated_and_corrupt_checkpoints_give_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let mut cfg = tiny_config();
    cfg.training.episodes = 5;
    train(&cfg, &opts(&out)).unwrap();
    let bytes = std::fs::read(out.join("checkpoint.pt")).unwrap();
    let cut = d.path().join("cut.pt");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = checkpoint::load(&cut).err().unwrap().to_string();
    assert!(e.contains("cut.pt") && e.contains("truncated"), "{e}");
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 3;
    for b in &mut flipped[mid..mid + 64] {
        *b ^= 0xff;
    }
    let bad = d.path().join("flipped.pt");
    std::fs::write(&bad, &flipped).unwrap();
    // A flip inside raw tensor bytes can go unnoticed by the archive; anything else
    // must be an error that names the file. Never a panic.
    match checkpoint::load(&bad) {
        Err(e) => assert!(e.to_string().contains("flipped.pt"), "{e}"),
        Ok(ck) => assert_eq!(ck.config, cfg),
    }
    let e = checkpoint::load(&d.path().join("missing.pt"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("does not exist"), "{e}");
}
