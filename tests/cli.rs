//! The command line on bad input: a clear message naming the file or key, exit code 2
//! for what the user can fix, never a panic, nothing half-written.

mod common;
use common::{stderr, uavroute, write};

fn assert_usage_error(args: &[&str], needle: &str) {
    let o = uavroute(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    assert!(e.contains(needle), "{args:?}: expected '{needle}' in: {e}");
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn help_works_for_every_subcommand() {
    for sub in ["train", "eval", "export", "simulate"] {
        let o = uavroute(&[sub, "--help"]);
        assert!(o.status.success(), "{sub}");
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"));
    }
}

#[test]
fn config_errors_name_the_key_and_exit_2() {
    let d = tempfile::tempdir().unwrap();
    let unknown = write(d.path(), "u.yaml", "replay:\n  alpah: 0.5\n");
    assert_usage_error(
        &["train", "--config", &unknown, "--out", "/tmp/never"],
        "alpah",
    );
    let wrong = write(d.path(), "w.yaml", "env:\n  num_envs: lots\n");
    assert_usage_error(&["train", "--config", &wrong], "env.num_envs");
    let range = write(d.path(), "r.yaml", "maneuvers:\n  ny_max: 0.5\n");
    assert_usage_error(&["train", "--config", &range], "maneuvers.ny_max");
    let broken = write(d.path(), "b.yaml", "env: [unclosed\n");
    assert_usage_error(&["train", "--config", &broken], "b.yaml");
    assert_usage_error(
        &["train", "--config", "/nonexistent/c.yaml"],
        "/nonexistent/c.yaml",
    );
    assert_usage_error(&["train", "--set", "replay.alpha"], "key=value");
    assert_usage_error(&["train", "--set", "replay.capacity=-3"], "replay.capacity");
    assert_usage_error(&["train", "--set", "env.d_min=40000"], "env.d_min");
    assert!(
        !std::path::Path::new("/tmp/never").exists(),
        "no output folder for a bad config"
    );
}

#[test]
fn bad_policies_and_checkpoints_are_explained() {
    let d = tempfile::tempdir().unwrap();
    assert_usage_error(&["eval", "--policy", "nosuch"], "neither pursuit");
    let junk = write(d.path(), "junk.pt", "this is not a checkpoint");
    let o = uavroute(&["eval", "--policy", &junk, "--episodes", "5"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not a uavroute checkpoint"),
        "{}",
        stderr(&o)
    );
    let o = uavroute(&["export", "--checkpoint", "/nonexistent/best.pt"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    assert_usage_error(&["simulate", "--start", "1,2"], "--start");
}

#[test]
fn simulate_writes_a_trajectory() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("t.csv");
    let o = uavroute(&[
        "simulate",
        "--start",
        "-8000,3000,90",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("success"));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "step,north_m,east_m,psi_rad,action,reward");
    assert!(lines[1].starts_with("0,-8000.000,3000.000"));
    assert!(lines.len() > 30);
}

#[test]
fn the_shipped_policy_evaluates_without_training() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("eval.json");
    let o = uavroute(&[
        "eval",
        "--policy",
        "models/default/best.pt",
        "--episodes",
        "300",
        "--no-reference",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let rate = v["reports"][0]["success_rate"].as_f64().unwrap();
    assert!(rate > 0.95, "shipped policy wins {rate}");
    let exported = uavroute(&[
        "eval",
        "--policy",
        "models/default/policy.pt",
        "--episodes",
        "300",
        "--no-reference",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(exported.status.success(), "{}", stderr(&exported));
    let v2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(
        v2["reports"][0]["successes"], v["reports"][0]["successes"],
        "export acts like the checkpoint"
    );
}

#[test]
fn rerunning_the_default_train_command_starts_a_new_folder() {
    let d = tempfile::tempdir().unwrap();
    let runs = format!("logging.runs_dir={}", d.path().display());
    let args = [
        "train",
        "--quiet",
        "--set",
        &runs,
        "--set",
        "training.episodes=2",
        "--set",
        "training.heldout_every=0",
        "--set",
        "env.max_steps=50",
    ];
    for _ in 0..2 {
        let o = uavroute(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert!(d.path().join("default-seed1/checkpoint.pt").is_file());
    assert!(d.path().join("default-seed1-2/checkpoint.pt").is_file());
    let first = d.path().join("default-seed1");
    let o = uavroute(&[
        "train",
        "--quiet",
        "--out",
        first.to_str().unwrap(),
        "--set",
        "training.episodes=2",
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "an explicit --out that holds a run is refused"
    );
}
