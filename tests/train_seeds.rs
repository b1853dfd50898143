//! `train --seeds`: a batch of seeds is S independent runs. Seed k in a batch is the
//! run `train --set seed=k` gives alone, bit for bit; changing one seed of a batch
//! leaves the others' runs as they were; a seed that finishes first stops changing;
//! a batch resumes bit-identically; every seed's folder is a single run's.

mod common;
use common::tiny_config;
use std::path::Path;
use tch::Tensor;
use uavroute::io::checkpoint::{self, Checkpoint, RunState};
use uavroute::training::seeds::{train_seeds, SeedsOptions};
use uavroute::training::train::{train, TrainOptions};
use uavroute::Config;

fn batch(cfg: &Config, out: &Path, seeds: &[u64], resume: bool) {
    train_seeds(cfg, &options(out, seeds, resume, None)).unwrap();
}

fn options(out: &Path, seeds: &[u64], resume: bool, stream: Option<&Path>) -> SeedsOptions {
    SeedsOptions {
        out: out.to_path_buf(),
        seeds: seeds.to_vec(),
        resume,
        force: false,
        progress: false,
        progress_json: stream.map(Path::to_path_buf),
    }
}

/// A batch with `--progress-json` to `stream`; the stream's lines.
fn streamed_batch(
    cfg: &Config,
    out: &Path,
    seeds: &[u64],
    resume: bool,
    stream: &Path,
) -> Vec<serde_json::Value> {
    train_seeds(cfg, &options(out, seeds, resume, Some(stream))).unwrap();
    std::fs::read_to_string(stream)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn single(cfg: &Config, out: &Path, seed: u64) {
    let mut c = cfg.clone();
    c.seed = seed;
    let opts = TrainOptions {
        out: out.to_path_buf(),
        resume: false,
        force: false,
        progress: false,
        progress_json: None,
    };
    train(&c, &opts).unwrap();
}

/// A run's logs without the wall-clock columns (steps per second).
fn logs(dir: &Path) -> Vec<String> {
    ["episodes.csv", "heldout.csv", "learner.csv"]
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(dir.join(f)).unwrap();
            text.lines()
                .map(|l| l.split(',').take(7).collect::<Vec<_>>().join(","))
                .collect::<Vec<_>>()
                .join("\n")
        })
        .collect()
}

fn full(dir: &Path) -> Box<RunState> {
    match checkpoint::load(&dir.join("checkpoint.pt")).unwrap() {
        Checkpoint::Full(s) => s,
        Checkpoint::Policy(_) => panic!("checkpoint.pt is a full checkpoint"),
    }
}

fn same(a: &[(String, Tensor)], b: &[(String, Tensor)]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.0 == y.0 && x.1.equal(&y.1))
}

/// Everything a run's checkpoint holds, compared exactly: weights, target, Adam's
/// step and moments, counters, progress, replay memory and env streams.
fn assert_same_run(a: &Path, b: &Path) {
    assert_eq!(logs(a), logs(b), "{} vs {}", a.display(), b.display());
    let (x, y) = (full(a), full(b));
    assert!(same(&x.learner.online, &y.learner.online), "online weights");
    assert!(same(&x.learner.target, &y.learner.target), "target weights");
    let (ma, mb) = (x.learner.adam.unwrap(), y.learner.adam.unwrap());
    assert_eq!(ma.step, mb.step);
    assert!(
        ma.exp_avg.equal(&mb.exp_avg) && ma.exp_avg_sq.equal(&mb.exp_avg_sq),
        "Adam"
    );
    assert_eq!(x.learner.counters, y.learner.counters);
    assert_eq!(
        serde_json::to_string(&x.progress).unwrap(),
        serde_json::to_string(&y.progress).unwrap()
    );
    assert!(x.replay == y.replay, "replay memory");
    assert_eq!(
        serde_json::to_string(&x.envs).unwrap(),
        serde_json::to_string(&y.envs).unwrap(),
        "env streams"
    );
}

/// Seeds of one batch step in lockstep but finish apart: the tiny config's episodes
/// end at different env steps for different seeds.
#[test]
fn a_seed_in_a_batch_is_its_run_alone() {
    let d = tempfile::tempdir().unwrap();
    let cfg = tiny_config();
    batch(&cfg, &d.path().join("b"), &[1, 2, 3], false);
    for seed in [1, 3] {
        let alone = d.path().join(format!("s{seed}"));
        single(&cfg, &alone, seed);
        assert_same_run(&d.path().join(format!("b/seed{seed}")), &alone);
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("b/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["seeds"].as_array().unwrap().len(), 3);
    let finals: Vec<f64> = (0..3)
        .map(|i| s["seeds"][i]["final_heldout"].as_f64().unwrap())
        .collect();
    let iqm = s["final_heldout"]["iqm"].as_f64().unwrap();
    assert_eq!(iqm, uavroute::training::seeds::iqm(&finals), "{s}");
    // They did finish at different env steps: the first to finish left the stack.
    let steps: Vec<u64> = [1, 2, 3]
        .iter()
        .map(|k| {
            full(&d.path().join(format!("b/seed{k}")))
                .progress
                .env_steps
        })
        .collect();
    assert!(steps.iter().any(|&s| s != steps[0]), "{steps:?}");
}

#[test]
fn changing_one_seed_leaves_the_others_unchanged() {
    let d = tempfile::tempdir().unwrap();
    let cfg = tiny_config();
    batch(&cfg, &d.path().join("a"), &[1, 2, 5], false);
    batch(&cfg, &d.path().join("b"), &[1, 2, 6], false);
    for seed in [1, 2] {
        let p = format!("seed{seed}");
        assert_same_run(&d.path().join("a").join(&p), &d.path().join("b").join(&p));
    }
    assert_ne!(
        logs(&d.path().join("a/seed5")),
        logs(&d.path().join("b/seed6")),
        "different seeds give different runs"
    );
}

/// Stopped on a step budget (all seeds at one env step) and resumed, a batch is the
/// batch run straight through (no held-out evaluations: the budget's end evaluates the
/// final network, which the straight run does not).
#[test]
fn a_batch_resumes_bit_identically() {
    let d = tempfile::tempdir().unwrap();
    let mut long = tiny_config();
    long.training.episodes = 1000;
    long.training.heldout_every = 0;
    long.training.max_env_steps = Some(6000);
    let mut short = long.clone();
    short.training.max_env_steps = Some(3000);
    batch(&long, &d.path().join("straight"), &[4, 7], false);
    let split = d.path().join("split");
    batch(&short, &split, &[4, 7], false);
    batch(&long, &split, &[4, 7], true);
    for seed in [4, 7] {
        let p = format!("seed{seed}");
        assert_same_run(&d.path().join("straight").join(&p), &split.join(&p));
    }
}

/// A kill while the batch writes its checkpoints: before the commit mark, a seed's half
/// written next generation is dropped (every seed resumes from the previous one); after
/// it, the renames are finished. Either way the batch resumes at one env step, bit for
/// bit the run straight through.
#[test]
fn a_batch_killed_while_checkpointing_resumes_at_one_step() {
    let d = tempfile::tempdir().unwrap();
    let mut long = tiny_config();
    long.training.episodes = 1000;
    long.training.heldout_every = 0;
    long.training.max_env_steps = Some(6000);
    let mut short = long.clone();
    short.training.max_env_steps = Some(3000);
    batch(&long, &d.path().join("straight"), &[4, 7], false);
    for committed in [false, true] {
        let split = d.path().join(format!("split-{committed}"));
        batch(&short, &split, &[4, 7], false);
        let next = split.join("seed4/checkpoint.pt.next");
        if committed {
            // Seed 7 renamed already; seed 4's whole next generation is still beside it.
            std::fs::rename(split.join("seed4/checkpoint.pt"), &next).unwrap();
            std::fs::write(split.join("checkpoint.commit"), "x").unwrap();
        } else {
            std::fs::write(&next, b"torn").unwrap();
        }
        batch(&long, &split, &[4, 7], true);
        assert!(!next.exists() && !split.join("checkpoint.commit").exists());
        for seed in [4, 7] {
            let p = format!("seed{seed}");
            assert_same_run(&d.path().join("straight").join(&p), &split.join(&p));
        }
    }
}

/// A seed's folder is a single run's: `train --resume` continues it alone.
#[test]
fn a_seed_folder_resumes_on_its_own() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config();
    cfg.training.episodes = 1000;
    cfg.training.max_env_steps = Some(3000);
    batch(&cfg, &d.path().join("b"), &[2, 3], false);
    let dir = d.path().join("b/seed3");
    let mut more = Config::load(&dir.join("config.yaml"), &[]).unwrap();
    assert_eq!(more.seed, 3);
    more.training.max_env_steps = Some(5000);
    let opts = TrainOptions {
        out: dir.clone(),
        resume: true,
        force: false,
        progress: false,
        progress_json: None,
    };
    let s = train(&more, &opts).unwrap();
    assert_eq!(s.env_steps, 5000);
}

#[test]
fn a_batch_refuses_another_seed_list_on_resume() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config();
    cfg.training.max_env_steps = Some(1000);
    batch(&cfg, &d.path().join("b"), &[1, 2], false);
    let opts = options(&d.path().join("b"), &[1, 3], true, None);
    let e = format!("{:#}", train_seeds(&cfg, &opts).unwrap_err());
    assert!(e.contains("cannot resume with seeds"), "{e}");
}

/// The batch's progress stream (what scripts/sweep.py reads): its `heldout_success` is
/// the IQM over the seeds of their k-th held-out evaluation, `episode` the fewest any
/// seed has flown, a `checkpoint` line follows each batch checkpoint, `done` ends it.
#[test]
fn the_batch_progress_stream_reports_the_seeds_as_replicates() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config();
    cfg.logging.progress_every = 10;
    let stream = d.path().join("progress.jsonl");
    let lines = streamed_batch(&cfg, &d.path().join("b"), &[1, 2, 3], false, &stream);
    let heldout = |k: u64| -> Vec<f64> {
        std::fs::read_to_string(d.path().join(format!("b/seed{k}/heldout.csv")))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect()
    };
    let per_seed: Vec<Vec<f64>> = [1, 2, 3].iter().map(|&k| heldout(k)).collect();
    let rounds = per_seed.iter().map(Vec::len).min().unwrap();
    let reported: Vec<f64> = lines
        .iter()
        .filter(|l| l["event"] == "heldout")
        .map(|l| l["heldout_success"].as_f64().unwrap())
        .collect();
    let want: Vec<f64> = (0..rounds)
        .map(|k| uavroute::training::seeds::iqm(&per_seed.iter().map(|h| h[k]).collect::<Vec<_>>()))
        .collect();
    assert_eq!(reported.len(), want.len(), "{lines:?}");
    for (a, b) in reported.iter().zip(&want) {
        assert!((a - b).abs() < 1e-9, "{reported:?} vs {want:?}");
    }
    assert!(lines.iter().any(|l| l["event"] == "checkpoint"));
    let last = lines.last().unwrap();
    assert_eq!(last["event"], "done");
    assert_eq!(last["interrupted"], false);
    assert_eq!(last["episode"], 30);
    let episodes: Vec<u64> = lines
        .iter()
        .map(|l| l["episode"].as_u64().unwrap())
        .collect();
    assert!(episodes.windows(2).all(|w| w[0] <= w[1]), "{episodes:?}");
    let every_ten: Vec<u64> = lines
        .iter()
        .filter(|l| l["event"] == "episodes")
        .map(|l| l["episode"].as_u64().unwrap())
        .collect();
    assert_eq!(every_ten, [10, 20, 30]);
    // The last held-out figure is the IQM of the final networks' evaluations.
    let finals: Vec<f64> = per_seed.iter().map(|h| h[h.len() - 1]).collect();
    let last = lines
        .iter()
        .rev()
        .find(|l| l["event"] == "heldout")
        .unwrap();
    let want = uavroute::training::seeds::iqm(&finals);
    assert!((last["heldout_success"].as_f64().unwrap() - want).abs() < 1e-9);
}

/// A resumed batch's stream goes on from the rounds before the resume (read from the
/// seeds' heldout.csv), and ends with the IQM of the final networks' evaluations.
#[test]
fn a_resumed_batch_stream_ends_with_the_final_networks_iqm() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config();
    cfg.training.episodes = 60;
    let mut short = cfg.clone();
    short.training.max_env_steps = Some(4000);
    let out = d.path().join("b");
    batch(&short, &out, &[1, 2, 3], false);
    let stream = d.path().join("resumed.jsonl");
    let lines = streamed_batch(&cfg, &out, &[1, 2, 3], true, &stream);
    let finals: Vec<f64> = [1, 2, 3]
        .iter()
        .map(|k| {
            let text = std::fs::read_to_string(out.join(format!("seed{k}/heldout.csv"))).unwrap();
            text.lines()
                .last()
                .unwrap()
                .split(',')
                .nth(2)
                .unwrap()
                .parse()
                .unwrap()
        })
        .collect();
    let last = lines
        .iter()
        .rev()
        .find(|l| l["event"] == "heldout")
        .unwrap();
    let want = uavroute::training::seeds::iqm(&finals);
    assert!(
        (last["heldout_success"].as_f64().unwrap() - want).abs() < 1e-9,
        "{lines:?}"
    );
    let done = lines.last().unwrap();
    assert_eq!(
        (done["event"].as_str(), done["episode"].as_u64()),
        (Some("done"), Some(60))
    );
}
