//! Training end to end on a tiny budget: outputs, checkpoint round trip, resume,
//! reproducibility, and refusal to mix runs.

mod common;
use common::tiny_config;
use std::path::Path;
use uavroute::agent::learner::Learner;
use uavroute::agent::nstep::NStep;
use uavroute::agent::replay::{Batch, Replay};
use uavroute::io::checkpoint::{self, Checkpoint, RunState};
use uavroute::training::train::{train, TrainOptions};
use uavroute::{EnvBatch, Task};

fn critic_from_checkpoint(
    p: &Path,
) -> anyhow::Result<(uavroute::agent::critic::Critic, uavroute::Config)> {
    checkpoint::load_critic(p)
}

fn opts(out: &Path) -> TrainOptions {
    TrainOptions {
        out: out.to_path_buf(),
        resume: false,
        force: false,
        progress: false,
        progress_json: None,
    }
}

fn probe() -> Vec<f32> {
    (0..30).map(|i| (i as f32 * 0.37).sin()).collect()
}

#[test]
fn a_run_writes_its_outputs() {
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
    let events = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("events.out.tfevents")
        })
        .count();
    assert_eq!(events, 1, "one event file, in the run folder itself");
    let written = uavroute::Config::load(&out.join("config.yaml"), &[]).unwrap();
    assert_eq!(written, cfg);
    match checkpoint::load(&out.join("checkpoint.pt")).unwrap() {
        Checkpoint::Full(r) => {
            assert_eq!(r.progress.episodes, 30);
            assert_eq!(r.progress.env_steps, s.env_steps);
            assert_eq!(r.learner.counters.grad_steps, s.grad_steps);
            assert!(r.learner.adam.is_some(), "Adam's moments are saved");
            assert_eq!(
                r.replay.meta.len as u64,
                s.env_steps.min(cfg.replay.capacity as u64)
            );
        }
        Checkpoint::Policy(_) => panic!("checkpoint.pt must be a full checkpoint"),
    }
    assert!(matches!(
        checkpoint::load(&out.join("best.pt")).unwrap(),
        Checkpoint::Policy(_)
    ));
}

/// A run state in memory, as the trainer would save it after some learning.
fn learned_state(cfg: &uavroute::Config) -> (Learner, RunState) {
    let task = Task::from_config(cfg);
    let mut learner = Learner::new(cfg, task.maneuvers.len()).unwrap();
    let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
    let envs = EnvBatch::with_streams(task.clone(), cfg.env.num_envs, cfg.seed);
    for i in 0..100 {
        let o: Vec<f32> = (0..task.obs_dim())
            .map(|k| ((i * 3 + k) as f32 * 0.1).sin())
            .collect();
        replay.push(&o, i % 5, 0.1 * i as f32, &o, 0.99);
    }
    let mut batch = Batch::default();
    let mut td = vec![];
    for _ in 0..20 {
        replay.sample(16, &mut batch);
        learner.learn(&batch, &mut td).unwrap();
        replay.update_priorities(&batch.index, &td).unwrap();
    }
    let state = RunState {
        config: cfg.clone(),
        progress: Default::default(),
        learner: learner.state(),
        replay: replay.state(),
        envs: envs.state.clone(),
        nstep: NStep::new(cfg.env.num_envs, 3, 0.99, true),
    };
    (learner, state)
}

#[test]
fn save_then_load_gives_the_in_memory_network_and_state() {
    let d = tempfile::tempdir().unwrap();
    let cfg = tiny_config();
    let (learner, state) = learned_state(&cfg);
    let path = d.path().join("ck.pt");
    checkpoint::save_full(&path, &state).unwrap();
    let (critic, back_cfg) = checkpoint::load_critic(&path).unwrap();
    assert_eq!(back_cfg, cfg);
    assert_eq!(
        critic.q_values(&probe()),
        learner.online().q_values(&probe())
    );
    let Checkpoint::Full(back) = checkpoint::load(&path).unwrap() else {
        panic!("full checkpoint expected")
    };
    assert_eq!(back.replay, state.replay);
    // Floats survive the JSON side bit for bit (serde_json's float_roundtrip).
    assert_eq!(back.envs.x, state.envs.x);
    assert_eq!(back.envs.z, state.envs.z);
    assert_eq!(back.nstep, state.nstep);
    let (a, b) = (back.learner.adam.unwrap(), state.learner.adam.unwrap());
    assert_eq!(a.step, b.step);
    assert!(a.exp_avg.equal(&b.exp_avg) && a.exp_avg_sq.equal(&b.exp_avg_sq));
    // A second save of what was loaded is byte-identical.
    let again = RunState {
        learner: uavroute::agent::learner::LearnerState {
            adam: Some(a),
            ..back.learner
        },
        ..*back
    };
    // Same file name in another folder: the archive records the file's stem.
    std::fs::create_dir(d.path().join("again")).unwrap();
    let path2 = d.path().join("again/ck.pt");
    checkpoint::save_full(&path2, &again).unwrap();
    assert!(
        std::fs::read(&path).unwrap() == std::fs::read(&path2).unwrap(),
        "a re-save of a loaded checkpoint is byte-identical"
    );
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
fn an_interrupted_and_resumed_run_is_bit_identical_to_an_uninterrupted_one() {
    let d = tempfile::tempdir().unwrap();
    let mut full_cfg = tiny_config();
    full_cfg.training.heldout_every = 0;
    full_cfg.agent.n_step = 3;
    let full = train(&full_cfg, &opts(&d.path().join("full"))).unwrap();

    // Stopped by an env-step budget mid-training (episodes in flight, n-step queues
    // non-empty, Adam warm), then resumed with the full budget.
    let mut half_cfg = full_cfg.clone();
    half_cfg.training.max_env_steps = Some(1200);
    let out = d.path().join("resumed");
    let half = train(&half_cfg, &opts(&out)).unwrap();
    assert!(half.episodes < full.episodes && half.grad_steps > 0);
    let mut o = opts(&out);
    o.resume = true;
    let resumed = train(&full_cfg, &o).unwrap();
    assert_eq!(resumed.episodes, full.episodes);
    assert_eq!(resumed.env_steps, full.env_steps);
    assert_eq!(resumed.grad_steps, full.grad_steps);
    let read = |p: &Path, f: &str| std::fs::read_to_string(p.join(f)).unwrap();
    let rows = |text: String| -> Vec<String> {
        // Every column but the wall-clock rates.
        text.lines()
            .map(|l| l.split(',').take(7).collect::<Vec<_>>().join(","))
            .collect()
    };
    let full_dir = d.path().join("full");
    assert_eq!(read(&out, "episodes.csv"), read(&full_dir, "episodes.csv"));
    assert_eq!(
        rows(read(&out, "learner.csv")),
        rows(read(&full_dir, "learner.csv"))
    );
    assert!(
        std::fs::read(out.join("checkpoint.pt")).unwrap()
            == std::fs::read(full_dir.join("checkpoint.pt")).unwrap(),
        "weights, Adam's moments, replay, envs, queues, RNGs and counters all equal"
    );
}

/// With demonstrations the memory's ring wraps round the kept rows: they are still the
/// first rows at the end, and a resumed run is the uninterrupted one bit for bit.
#[test]
fn demonstrations_stay_in_the_memory_through_training_and_a_resume() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config();
    cfg.training.heldout_every = 0;
    cfg.replay.demonstrations.policy = Some("pursuit".into());
    cfg.replay.demonstrations.episodes = 8;
    let task = Task::from_config(&cfg);
    let mut demo = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
    let flown = uavroute::training::demonstrations::fill(&task, &cfg, &mut demo)
        .unwrap()
        .unwrap();
    let kept = demo.kept();
    assert!(kept > 100 && flown.successes > 0);
    // A ring far smaller than the run's env steps.
    cfg.replay.capacity = kept + 500;
    let full_dir = d.path().join("full");
    let full = train(&cfg, &opts(&full_dir)).unwrap();
    assert_eq!(full.demonstration_transitions, kept);
    assert_eq!(full.demonstration_episodes, 8);
    assert_eq!(full.demonstration_successes, flown.successes);
    assert!(full.env_steps > 2000, "the ring wrapped");

    let mut half_cfg = cfg.clone();
    half_cfg.training.max_env_steps = Some(1200);
    let out = d.path().join("resumed");
    train(&half_cfg, &opts(&out)).unwrap();
    let mut o = opts(&out);
    o.resume = true;
    let resumed = train(&cfg, &o).unwrap();
    assert_eq!(
        (
            resumed.demonstration_episodes,
            resumed.demonstration_successes
        ),
        (8, flown.successes),
        "the demonstrator's counts survive the resume"
    );
    let bytes = |p: &Path| std::fs::read(p.join("checkpoint.pt")).unwrap();
    assert!(bytes(&out) == bytes(&full_dir), "resumed = uninterrupted");

    let Checkpoint::Full(s) = checkpoint::load(&full_dir.join("checkpoint.pt")).unwrap() else {
        panic!("a full checkpoint");
    };
    let w = task.obs_dim();
    let demo_state = demo.state();
    assert_eq!(s.replay.meta.kept, kept);
    assert_eq!(s.replay.data.action[..kept], demo_state.data.action[..]);
    assert_eq!(s.replay.data.obs[..kept * w], demo_state.data.obs[..]);
}

#[test]
fn resume_refuses_overrides_that_contradict_the_saved_state() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config();
    cfg.training.episodes = 5;
    let out = d.path().join("run");
    train(&cfg, &opts(&out)).unwrap();
    let before = std::fs::read(out.join("checkpoint.pt")).unwrap();
    let mut o = opts(&out);
    o.resume = true;
    for (key, change) in [
        ("replay.alpha", "replay.alpha=0.7"),
        ("replay.capacity", "replay.capacity=20000"),
        ("env", "env.num_envs=8"),
        ("agent.hidden", "agent.hidden=[8]"),
        ("observation", "observation.encoding=paper"),
        ("maneuvers", "maneuvers.ny_max=4"),
        ("agent.n_step", "agent.n_step=4"),
        ("scenario", "scenario.wind.observed=false"),
        ("scenario", "scenario.approach.enabled=true"),
        ("scenario", "scenario.wind.max_speed=20"),
        ("replay.beta0", "replay.beta0=0.9"),
        (
            "replay.demonstrations",
            "replay.demonstrations.policy=pursuit",
        ),
        ("training.heldout_seed", "training.heldout_seed=5"),
        ("training.best_by", "training.best_by=success_then_steps"),
    ] {
        let bad = uavroute::Config::from_yaml(&cfg.to_yaml(), &[change.to_string()]).unwrap();
        let e = train(&bad, &o).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains(&format!("'{key}'")), "{change}: {msg}");
        assert_eq!(uavroute::cli::exit_code(&e), 2, "{change}");
        assert_eq!(
            std::fs::read(out.join("checkpoint.pt")).unwrap(),
            before,
            "untouched"
        );
    }
    // Keys the saved state does not depend on may change, and take effect: the new
    // learning rate in every learner row after the checkpoint, ε = 0 in every episode.
    let saved_grads = {
        let text = std::fs::read_to_string(out.join("learner.csv")).unwrap();
        text.lines().count()
    };
    let mut more = cfg.clone();
    more.training.episodes = 12;
    more.agent.lr = 5e-4;
    more.agent.lr_decay_steps = 0;
    more.agent.eps_start = 0.0;
    more.agent.eps_end = 0.0;
    assert_eq!(train(&more, &o).unwrap().episodes, 12);
    let col = |file: &str, name: &str| -> Vec<(u64, f64)> {
        let text = std::fs::read_to_string(out.join(file)).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let j = header.iter().position(|h| *h == name).unwrap();
        lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f[0].parse().unwrap(), f[j].parse().unwrap())
            })
            .collect()
    };
    let eps = col("episodes.csv", "epsilon");
    assert!(eps[..5].iter().all(|&(_, e)| e > 0.0), "{eps:?}");
    assert!(eps[5..].iter().all(|&(_, e)| e == 0.0), "{eps:?}");
    let lr = col("learner.csv", "lr");
    assert!(lr.len() > saved_grads, "rows after the resume: {lr:?}");
    assert!(
        lr[saved_grads - 1..].iter().all(|&(_, r)| r == 5e-4),
        "{lr:?}"
    );
    assert!(
        lr[..saved_grads - 1].iter().all(|&(_, r)| r != 5e-4),
        "{lr:?}"
    );
}

/// The episode of the first 90 % rolling success is part of the saved progress: a run
/// that reached it before an interruption reports the same episode after the resume
/// (not the first episode after it) and no seconds for it.
#[test]
fn the_episode_that_reached_90_percent_survives_a_resume() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config();
    // A small area and a one-episode window: the first success is the "90 %" point.
    cfg.env.area_size = 5000.0;
    cfg.logging.rolling_window = 1;
    cfg.training.heldout_every = 0;
    let full = train(&cfg, &opts(&d.path().join("full"))).unwrap();
    let first = full.episodes_to_90.expect("a success in 30 episodes");
    let rows = std::fs::read_to_string(d.path().join("full/episodes.csv")).unwrap();
    let at: u64 = rows
        .lines()
        .nth(first)
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    // Stopped a few lockstep steps after that episode, then resumed.
    let mut half = cfg.clone();
    half.training.max_env_steps = Some(at + 8);
    let out = d.path().join("resumed");
    let h = train(&half, &opts(&out)).unwrap();
    assert_eq!(h.episodes_to_90, Some(first));
    assert!(h.episodes < full.episodes);
    let mut o = opts(&out);
    o.resume = true;
    let r = train(&cfg, &o).unwrap();
    assert_eq!(r.episodes_to_90, Some(first));
    assert_eq!(r.seconds_to_90, None, "reached before this process started");
}

#[test]
fn an_occupied_folder_is_refused_without_force_or_resume() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let mut cfg = tiny_config();
    cfg.training.episodes = 5;
    cfg.training.heldout_every = 0;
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
    // One bit flipped inside tensor data: the weights, the replay memory, the meta.
    // libtorch's archive checks no CRC, so only the checksum can notice these.
    let Checkpoint::Full(orig) = checkpoint::load(&out.join("checkpoint.pt")).unwrap() else {
        panic!("full checkpoint expected")
    };
    let f32_bytes = |t: &tch::Tensor| -> Vec<u8> {
        Vec::<f32>::try_from(t.flatten(0, -1))
            .unwrap()
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect()
    };
    let weights = f32_bytes(&orig.learner.online[0].1.contiguous());
    let replay: Vec<u8> = orig
        .replay
        .data
        .obs
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let bad = d.path().join("flipped.pt");
    for (what, needle) in [
        ("weights", &weights[..32]),
        ("replay", &replay[..32]),
        ("meta", &b"\"progress\""[..]),
    ] {
        let at = bytes
            .windows(needle.len())
            .position(|w| w == needle)
            .unwrap_or_else(|| panic!("{what} bytes found in the file"))
            + needle.len() / 2;
        let mut one = bytes.clone();
        one[at] ^= 0x01;
        std::fs::write(&bad, &one).unwrap();
        let e = checkpoint::load(&bad)
            .err()
            .unwrap_or_else(|| panic!("a bit flipped in the {what} went unnoticed"));
        assert!(e.to_string().contains("flipped.pt"), "{e}");
    }
    // A flip anywhere else either fails to load or changed nothing the file holds
    // (zip padding): never different data loaded as if it were fine.
    for at in (0..bytes.len()).step_by(bytes.len() / 97 + 1) {
        let mut one = bytes.clone();
        one[at] ^= 0x10;
        std::fs::write(&bad, &one).unwrap();
        if let Ok(Checkpoint::Full(r)) = checkpoint::load(&bad) {
            assert!(
                r.replay == orig.replay,
                "flip at {at} changed the replay memory"
            );
            assert!(r.learner.online[0].1.equal(&orig.learner.online[0].1));
        }
    }
    let e = checkpoint::load(&d.path().join("missing.pt"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("does not exist"), "{e}");
}

#[test]
fn a_run_stopped_by_its_env_step_budget_evaluates_its_final_network() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let mut cfg = tiny_config();
    cfg.training.episodes = 1000;
    cfg.training.max_env_steps = Some(1500);
    cfg.training.heldout_every = 1000; // never reached by the budget
    let s = train(&cfg, &opts(&out)).unwrap();
    assert!(s.episodes < 1000 && s.env_steps >= 1500);
    let heldout = std::fs::read_to_string(out.join("heldout.csv")).unwrap();
    let last = heldout.lines().last().unwrap();
    assert_eq!(
        last.split(',').next().unwrap(),
        s.episodes.to_string(),
        "the final network is evaluated: {heldout}"
    );
}
