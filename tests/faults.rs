//! Faults: SIGINT/SIGTERM during training, kill -9 while checkpoints are written,
//! an unwritable output folder.

mod common;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use uavroute::io::checkpoint;

fn spawn_train(out: &Path, extra: &[&str]) -> std::process::Child {
    let mut args = vec![
        "train".to_string(),
        "--quiet".into(),
        "--out".into(),
        out.to_string_lossy().into_owned(),
    ];
    for s in [
        "training.episodes=100000",
        "training.checkpoint_every=5",
        "training.heldout_every=0",
        "env.num_envs=4",
        "env.max_steps=200",
        "agent.warmup_steps=200",
    ] {
        args.push("--set".into());
        args.push(s.into());
    }
    args.extend(extra.iter().map(|s| s.to_string()));
    Command::new(env!("CARGO_BIN_EXE_uavroute"))
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn")
}

fn wait_for(path: &Path) {
    let t = Instant::now();
    while !path.exists() {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "no {}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn signal(child: &std::process::Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

#[test]
fn sigint_and_sigterm_checkpoint_and_exit_cleanly_then_resume_continues() {
    for sig in ["-INT", "-TERM"] {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("run");
        let child = spawn_train(&out, &[]);
        wait_for(&out.join("checkpoint.pt"));
        signal(&child, sig);
        let o = child.wait_with_output().unwrap();
        assert!(
            o.status.success(),
            "{sig}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(String::from_utf8_lossy(&o.stdout).contains("interrupted"));
        let episodes = episodes_of(&out.join("checkpoint.pt"));
        let logged = std::fs::read_to_string(out.join("episodes.csv"))
            .unwrap()
            .lines()
            .count()
            - 1;
        assert_eq!(logged, episodes, "the final checkpoint matches the log");

        let target = (episodes + 10).to_string();
        let o = common::uavroute(&[
            "train",
            "--quiet",
            "--resume",
            out.to_str().unwrap(),
            "--set",
            &format!("training.episodes={target}"),
        ]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        assert_eq!(episodes_of(&out.join("checkpoint.pt")), episodes + 10);
    }
}

/// Episodes recorded in a full checkpoint.
fn episodes_of(path: &std::path::Path) -> usize {
    match checkpoint::load(path).expect("checkpoint loads") {
        checkpoint::Checkpoint::Full(r) => r.progress.episodes,
        checkpoint::Checkpoint::Policy(_) => panic!("{} is not a full checkpoint", path.display()),
    }
}

#[test]
fn kill_9_while_checkpointing_leaves_a_loadable_checkpoint() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    // A large memory makes each checkpoint write take long enough to be hit.
    let mut child = spawn_train(
        &out,
        &[
            "--set",
            "replay.capacity=200000",
            "--set",
            "training.checkpoint_every=1",
        ],
    );
    wait_for(&out.join("checkpoint.pt"));
    std::thread::sleep(Duration::from_millis(700));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        episodes_of(&out.join("checkpoint.pt")) >= 1,
        "previous checkpoint intact"
    );
}

#[test]
fn unwritable_output_folder_fails_before_training() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("run");
    let o = common::uavroute(&[
        "train",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "training.episodes=1",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        common::stderr(&o).contains("cannot create output folder"),
        "{}",
        common::stderr(&o)
    );
}

/// The settings of the signalled-resume runs: held-out evaluations every 10 episodes
/// (so best.pt and the best score are part of what must match), checkpoints every 5.
const HELDOUT_RUN: [&str; 12] = [
    "--set",
    "training.episodes=60",
    "--set",
    "training.heldout_every=10",
    "--set",
    "training.heldout_episodes=20",
    "--set",
    "eval.num_envs=20",
    "--set",
    "agent.n_step=3",
    "--set",
    "logging.learner_every=20",
];

#[test]
fn a_signalled_and_resumed_run_is_bit_identical_to_an_uninterrupted_one_held_out_included() {
    let d = tempfile::tempdir().unwrap();
    let (full, cut) = (d.path().join("full"), d.path().join("cut"));
    let o = spawn_train(&full, &HELDOUT_RUN).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let child = spawn_train(&cut, &HELDOUT_RUN);
    wait_for(&cut.join("checkpoint.pt"));
    signal(&child, "-TERM");
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success());
    let stopped_at = episodes_of(&cut.join("checkpoint.pt"));
    assert!(stopped_at < 60, "stopped mid-run, at {stopped_at}");
    let mut args = vec!["train", "--quiet", "--resume", cut.to_str().unwrap()];
    args.extend(HELDOUT_RUN.iter().copied());
    let o = common::uavroute(&args);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let read = |dir: &Path, f: &str| std::fs::read(dir.join(f)).unwrap();
    for f in ["episodes.csv", "heldout.csv", "best.pt", "checkpoint.pt"] {
        assert!(read(&full, f) == read(&cut, f), "{f} differs");
    }
    let best = |dir: &Path| {
        let s: serde_json::Value = serde_json::from_slice(&read(dir, "summary.json")).unwrap();
        s["best_heldout"].clone()
    };
    assert!(best(&full).is_array());
    assert_eq!(best(&full), best(&cut));
}

/// A reader of `--progress-json -` that goes away (a broken pipe) stops the run like a
/// signal: exit 0, `interrupted`, a checkpoint that matches the log.
#[test]
fn a_dead_progress_reader_is_a_clean_stop_that_checkpoints() {
    use std::io::BufRead;
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let mut child = spawn_train(
        &out,
        &["--progress-json", "-", "--set", "logging.progress_every=1"],
    );
    let stdout = child.stdout.take().unwrap();
    let mut first = String::new();
    std::io::BufReader::new(stdout)
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with('{'), "{first}");
    // The reader (and with it the pipe's only read end) is dropped here.
    let o = child.wait_with_output().unwrap();
    assert!(
        o.status.success(),
        "{:?} {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["interrupted"], true);
    let episodes = episodes_of(&out.join("checkpoint.pt"));
    let logged = std::fs::read_to_string(out.join("episodes.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert!(episodes >= 1);
    assert_eq!(logged, episodes, "the final checkpoint matches the log");
}
