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
    // The rolling filter is a decision-time filter: training is refused, with the fix.
    let out = d.path().join("rolling");
    assert_usage_error(
        &[
            "train",
            "--set",
            "scenario.roll.enabled=true",
            "--set",
            "filter.walls=rolling",
            "--out",
            out.to_str().unwrap(),
        ],
        "train the network with filter.walls: none",
    );
    assert!(!out.exists(), "no run folder for a refused filter");
    assert!(
        !std::path::Path::new("/tmp/never").exists(),
        "no output folder for a bad config"
    );
}

#[test]
fn bad_policies_and_checkpoints_are_explained() {
    let d = tempfile::tempdir().unwrap();
    assert_usage_error(
        &["eval", "--policy", "nosuch"],
        "is neither shielded_pursuit",
    );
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
fn bad_scenario_values_and_baselines_that_do_not_apply_exit_2() {
    for (set, key) in [
        (
            "scenario.approach.tolerance_deg=0",
            "scenario.approach.tolerance_deg",
        ),
        (
            "scenario.approach.tolerance_deg=180",
            "scenario.approach.tolerance_deg",
        ),
        ("scenario.wind.max_speed=200", "scenario.wind.max_speed"),
        (
            "scenario.wind.direction_deg=.nan",
            "scenario.wind.direction_deg",
        ),
        ("scenario.wind.blows=1", "blows"),
    ] {
        assert_usage_error(&["train", "--set", set, "--out", "/tmp/never-scn"], key);
    }
    assert!(!std::path::Path::new("/tmp/never-scn").exists());
    assert_usage_error(
        &["eval", "--policy", "wind_pursuit"],
        "scenario.wind.enabled",
    );
    assert_usage_error(
        &["simulate", "--policy", "dubins"],
        "scenario.approach.enabled",
    );
    assert_usage_error(
        &["simulate", "--arrival-heading", "90"],
        "approach scenario",
    );
    let wind = ["--set", "scenario.wind.enabled=true"];
    assert_usage_error(&["simulate", wind[0], wind[1], "--wind", "250,0"], "--wind");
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

/// A policy behind a filter is reported with its network alone beside it, paired, and
/// what the filter changed; the filter's own name labels it (a baseline's is its own).
#[test]
fn eval_says_what_decided_for_a_filtered_policy() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("eval.json");
    let o = uavroute(&[
        "eval",
        "--policy",
        "models/route/policy.pt",
        "--episodes",
        "60",
        "--no-reference",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let (composed, alone) = (&v["reports"][0], &v["reports"][1]);
    assert!(composed["policy"]
        .as_str()
        .unwrap()
        .contains("filter (instant walls)"));
    assert!(alone["policy"].as_str().unwrap().contains("network alone"));
    assert!(alone.get("filter").is_none());
    let f = &composed["filter"];
    assert_eq!(f["filter"], "instant walls");
    assert_eq!(f["episodes"], 60, "one per episode, idle envs not counted");
    let changed = f["by_mask"].as_u64().unwrap();
    assert_eq!(f["by_prior"], 0);
    let decisions = f["decisions"].as_u64().unwrap();
    assert!(decisions >= 60 * 20 && changed < decisions);
    assert!(alone["paired"]["against"]
        .as_str()
        .unwrap()
        .contains("filter"));
}

/// Before version 3 a margin policy's graph computed the margins itself (and a shielded
/// run's mask was traced in): such an export is refused, naming the fix.
#[test]
fn a_version_2_margin_export_is_refused_with_the_fix() {
    let d = tempfile::tempdir().unwrap();
    let pt = d.path().join("old.pt");
    std::fs::copy("models/route/policy.pt", &pt).unwrap();
    let mut side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("models/route/policy.json").unwrap())
            .unwrap();
    side["version"] = 2.into();
    let fields = side["raw_fields"].as_array_mut().unwrap();
    fields.retain(|f| !f.as_str().unwrap().starts_with("margin"));
    std::fs::write(d.path().join("old.json"), side.to_string()).unwrap();
    let o = uavroute(&["eval", "--policy", pt.to_str().unwrap(), "--episodes", "2"]);
    assert_ne!(o.status.code(), Some(0));
    let e = stderr(&o);
    assert!(
        e.contains("export it again") && !e.contains("panicked"),
        "{e}"
    );
}

/// A training run of two short episodes without held-out evaluation.
const TINY_RUN: [&str; 6] = [
    "--set",
    "training.episodes=2",
    "--set",
    "training.heldout_every=0",
    "--set",
    "env.max_steps=50",
];

#[test]
fn rerunning_the_default_train_command_starts_a_new_folder() {
    let d = tempfile::tempdir().unwrap();
    let runs = format!("logging.runs_dir={}", d.path().display());
    let args = [&["train", "--quiet", "--set", &runs][..], &TINY_RUN].concat();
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

/// The config's `seeds` list trains a batch as `--seeds` does, and each seed's folder
/// holds a single run's config (its seed, no list), so it resumes alone.
#[test]
fn a_config_seed_list_trains_a_batch_of_single_runs() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("b");
    let head = ["train", "--quiet", "--out", out.to_str().unwrap()];
    let args = [&head[..], &["--set", "seeds=3,5"], &TINY_RUN].concat();
    let o = uavroute(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let listed = std::fs::read_to_string(out.join("seeds.json")).unwrap();
    assert!(
        listed.replace(char::is_whitespace, "").contains("[3,5]"),
        "{listed}"
    );
    for k in [3, 5] {
        let c = uavroute::Config::load(&out.join(format!("seed{k}/config.yaml")), &[]).unwrap();
        assert_eq!((c.seed, c.seeds), (k, None));
    }
    // The batch's shared config names the list trained, so it trains the batch again.
    let shared = uavroute::Config::load(&out.join("config.yaml"), &[]).unwrap();
    assert_eq!(shared.seeds.as_deref(), Some("3,5"));
    let o = uavroute(&["train", "--quiet", "--set", "seeds=2-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("seeds: '2-1'"), "{}", stderr(&o));
}

/// `train --progress-json`: one JSON object per line, `episodes` on every multiple of
/// `logging.progress_every`, `heldout` after each evaluation (with its success), a
/// `checkpoint` line per checkpoint and `done` last, after summary.json exists.
#[test]
fn the_progress_stream_has_one_line_per_event_in_order() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let stream = d.path().join("progress.jsonl");
    let o = uavroute(&[
        "train",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--progress-json",
        stream.to_str().unwrap(),
        "--set",
        "training.episodes=30",
        "--set",
        "training.heldout_every=10",
        "--set",
        "training.heldout_episodes=5",
        "--set",
        "training.checkpoint_every=15",
        "--set",
        "logging.progress_every=4",
        "--set",
        "agent.warmup_steps=200",
        "--set",
        "env.max_steps=100",
        "--set",
        "logging.learner_every=5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&stream)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line is one JSON object"))
        .collect();
    let of = |ev: &str| -> Vec<&serde_json::Value> {
        lines.iter().filter(|l| l["event"] == ev).collect()
    };
    let eps: Vec<u64> = of("episodes")
        .iter()
        .map(|l| l["episode"].as_u64().unwrap())
        .collect();
    assert_eq!(eps, vec![4, 8, 12, 16, 20, 24, 28]);
    let held: Vec<u64> = of("heldout")
        .iter()
        .map(|l| l["episode"].as_u64().unwrap())
        .collect();
    // After the lockstep step in which episode 10k finished (a step can finish several).
    assert_eq!(held.len(), 3, "{held:?}");
    assert!(
        held.iter()
            .zip([10, 20, 30])
            .all(|(&h, k)| h >= k && h < k + 16),
        "{held:?}"
    );
    assert!(of("heldout").iter().all(|l| l["heldout_success"].is_f64()));
    assert!(
        of("episodes")[0]["heldout_success"].is_null(),
        "null until known"
    );
    let ck: Vec<u64> = of("checkpoint")
        .iter()
        .map(|l| l["episode"].as_u64().unwrap())
        .collect();
    assert_eq!(
        ck,
        vec![15, 30, 30],
        "every checkpoint_every episodes and at the end"
    );
    let last = lines.last().unwrap();
    assert_eq!(last["event"], "done");
    assert_eq!(last["interrupted"], false);
    assert_eq!(last["episode"], 30);
    assert!(last["loss"].is_f64() && last["env_steps"].as_u64().unwrap() > 0);
    assert!(out.join("summary.json").is_file());
    let steps: Vec<u64> = lines
        .iter()
        .map(|l| l["env_steps"].as_u64().unwrap())
        .collect();
    assert!(
        steps.windows(2).all(|w| w[0] <= w[1]),
        "env steps never go back"
    );
}

/// A learned policy's inputs mean what they meant in training: overrides that keep the
/// input width but change its meaning (encoding, area scale, maneuvers, the scenario
/// switches) are refused, exit 2, naming the key; a `--config` that is not read says so.
#[test]
fn learned_policies_refuse_overrides_that_change_what_their_inputs_mean() {
    for (set, key) in [
        ("observation.encoding=paper", "'observation'"),
        ("env.area_size=30000", "'env.area_size'"),
        ("maneuvers.ny_max=4", "'maneuvers'"),
        ("scenario.wind.enabled=true", "'scenario.wind.enabled'"),
    ] {
        for policy in ["models/default/best.pt", "models/default/policy.pt"] {
            assert_usage_error(
                &[
                    "eval",
                    "--policy",
                    policy,
                    "--episodes",
                    "5",
                    "--no-reference",
                    "--set",
                    set,
                ],
                key,
            );
        }
    }
    // A change of the task that keeps the inputs' meaning is allowed, and an explicit
    // --config is reported as not read.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("eval.json");
    let o = uavroute(&[
        "eval",
        "--policy",
        "models/default/best.pt",
        "--config",
        "configs/wind.yaml",
        "--episodes",
        "5",
        "--no-reference",
        "--set",
        "env.max_steps=300",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--config configs/wind.yaml is ignored"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn eval_help_lists_every_baseline() {
    let o = uavroute(&["eval", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    for b in uavroute::policy::BASELINES {
        assert!(help.contains(&format!("`{b}`")), "{b} missing from: {help}");
    }
}

/// `train --progress-json -`: stdout is the JSON stream and nothing else (the human
/// summary goes to stderr).
#[test]
fn progress_json_on_stdout_is_pure_json_lines() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let o = uavroute(&[
        "train",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--progress-json",
        "-",
        "--set",
        "training.episodes=8",
        "--set",
        "training.heldout_every=0",
        "--set",
        "env.max_steps=100",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.lines().count() >= 2);
    for line in text.lines() {
        serde_json::from_str::<serde_json::Value>(line)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {line}"));
    }
    assert!(stderr(&o).contains("train done"), "{}", stderr(&o));
}

/// `simulate --plot` finds the plotting script at run time, not where the binary was
/// compiled: from a copy of the binary outside the repository, with UAVROUTE_ROOT.
#[test]
fn simulate_finds_the_plot_script_from_uavroute_root() {
    let d = tempfile::tempdir().unwrap();
    let exe = d.path().join("uavroute");
    std::fs::copy(env!("CARGO_BIN_EXE_uavroute"), &exe).unwrap();
    let run = |root: Option<&str>| {
        let mut c = std::process::Command::new(&exe);
        let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.yaml");
        c.args([
            "simulate", "--config", config, "--policy", "pursuit", "--plot",
        ])
        .arg(d.path().join("t.png"))
        .arg("--out")
        .arg(d.path().join("t.csv"))
        .current_dir(d.path());
        if let Some(r) = root {
            c.env("UAVROUTE_ROOT", r);
        }
        c.output().unwrap()
    };
    let lost = run(None);
    assert_eq!(lost.status.code(), Some(1));
    assert!(stderr(&lost).contains("UAVROUTE_ROOT"), "{}", stderr(&lost));
    let found = run(Some(env!("CARGO_MANIFEST_DIR")));
    assert!(found.status.success(), "{}", stderr(&found));
    assert!(d.path().join("t.png").is_file());
}

/// `--seed` reaches the random baseline: `--policy random` and its `--baselines` row
/// are the same stream on the same episodes.
#[test]
fn eval_seed_reaches_the_random_baseline() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("eval.json");
    let o = uavroute(&[
        "eval",
        "--policy",
        "random",
        "--seed",
        "7",
        "--episodes",
        "300",
        "--baselines",
        "--no-reference",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let reports = v["reports"].as_array().unwrap();
    let random_row = reports
        .iter()
        .skip(1)
        .find(|r| r["policy"] == "random")
        .unwrap();
    assert_eq!(reports[0]["successes"], random_row["successes"]);
    assert_eq!(random_row["paired"]["only_a_wins"], 0);
    assert_eq!(v["seed"], 7);
}

/// With `replay.demonstrations` the train summary says what the demonstrator flew, won
/// and left in the memory, as `summary.json` records it.
#[test]
fn the_train_summary_reports_the_demonstrations() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let o = uavroute(&[
        "train",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "training.episodes=2",
        "--set",
        "training.heldout_every=0",
        "--set",
        "replay.demonstrations.policy=pursuit",
        "--set",
        "replay.demonstrations.episodes=4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let line = format!(
        "demonstrations: 4 episodes flown, {} won, {} transitions kept in the memory",
        summary["demonstration_successes"], summary["demonstration_transitions"]
    );
    assert_eq!(summary["demonstration_episodes"], 4);
    assert!(summary["demonstration_transitions"].as_u64().unwrap() > 0);
    assert!(text.contains(&line), "expected '{line}' in: {text}");
}
