//! Faults: SIGINT/SIGTERM during training, kill -9 while checkpoints are written,
//! an unwritable output folder.

mod common;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use uavroute::training::checkpoint;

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
