//! Property test: whatever YAML a user writes, the loader answers Ok or a ConfigError,
//! never a panic; and what it accepts validates and builds a task that steps.

use proptest::prelude::*;
use uavroute::{Config, EnvBatch, StepOut, Task};

const KEYS: &[&str] = &[
    "seed",
    "env",
    "num_envs",
    "area_size",
    "d_min",
    "max_steps",
    "dt",
    "substeps",
    "integrator",
    "v0",
    "maneuvers",
    "ny_max",
    "list",
    "reward",
    "shaping",
    "success",
    "failure",
    "observation",
    "encoding",
    "agent",
    "hidden",
    "gamma",
    "lr",
    "batch_size",
    "tau",
    "grad_clip",
    "replay",
    "capacity",
    "alpha",
    "beta0",
    "kind",
    "training",
    "episodes",
    "eval",
    "logging",
    "bogus",
];

fn scalar() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        Just(".nan".to_string()),
        Just("-.inf".to_string()),
        Just("~".to_string()),
        Just("[]".to_string()),
        Just("[1, -2, 3.5]".to_string()),
        "[a-z_]{0,8}",
        Just("{a: 1}".to_string()),
    ]
}

fn document() -> impl Strategy<Value = String> {
    let line =
        (0..KEYS.len(), 0..KEYS.len(), scalar(), any::<bool>()).prop_map(|(a, b, v, nested)| {
            if nested {
                format!("{}:\n  {}: {}\n", KEYS[a], KEYS[b], v)
            } else {
                format!("{}: {}\n", KEYS[a], v)
            }
        });
    prop::collection::vec(line, 0..6).prop_map(|l| l.concat())
}

/// What the reader promises for any input: an error with a message, or a config that
/// validates and builds a task whose envs step (finite observations, a reward each).
fn accepted_configs_are_usable(
    r: Result<Config, uavroute::ConfigError>,
) -> Result<(), TestCaseError> {
    match r {
        Err(e) => prop_assert!(!e.to_string().is_empty()),
        Ok(c) => {
            prop_assert!(
                c.validate().is_ok(),
                "accepted but invalid: {:?}",
                c.validate()
            );
            let task = Task::from_config(&c);
            let last = task.maneuvers.len() - 1;
            let mut b = EnvBatch::with_streams(task, 2, c.seed);
            let mut out = StepOut::default();
            for _ in 0..3 {
                b.step(&[0, last], &mut out);
                prop_assert!(out.next_obs.iter().all(|v| v.is_finite()));
                prop_assert!(out.reward.iter().all(|v| v.is_finite()));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn structured_documents_never_panic(doc in document()) {
        accepted_configs_are_usable(Config::from_yaml(&doc, &[]))?;
    }

    #[test]
    fn arbitrary_text_never_panics(doc in "\\PC{0,200}") {
        accepted_configs_are_usable(Config::from_yaml(&doc, &[]))?;
    }

    #[test]
    fn arbitrary_overrides_never_panic(key in "[a-z_.]{0,20}", value in "\\PC{0,20}") {
        accepted_configs_are_usable(Config::from_yaml("", &[format!("{key}={value}")]))?;
    }
}

/// A random *valid* config, with every `Option` key sometimes set and sometimes null.
fn valid_config() -> impl Strategy<Value = Config> {
    (
        (any::<u64>(), 1usize..64, prop::option::of(0.001f64..1.0)),
        (
            prop::option::of(0.1f64..100.0),
            prop::option::of(1u64..1_000_000),
        ),
        (
            1usize..8,
            prop::collection::vec(1usize..128, 0..4),
            0.0f64..1.0,
        ),
        (
            any::<bool>(),
            prop::sample::select(vec!["paper", "relative", "area"]),
        ),
        prop::option::of(prop::collection::vec(
            (0.0f64..0.0001, 1.0f64..4.0, -80.0f64..80.0),
            1..6,
        )),
    )
        .prop_map(
            |((seed, envs, tau), (clip, max_steps), (n, hidden, cost), (snap, enc), list)| {
                let mut c = Config {
                    seed,
                    ..Config::default()
                };
                c.env.num_envs = envs;
                c.agent.tau = tau;
                c.agent.grad_clip = clip;
                c.agent.n_step = n;
                c.agent.hidden = hidden;
                c.training.max_env_steps = max_steps;
                c.reward.step_cost = cost;
                c.logging.heldout_snapshots = snap;
                c.observation.encoding = serde_yaml::from_str(enc).unwrap();
                c.maneuvers.list = list.map(|l| {
                    let mut specs: Vec<_> = l
                        .into_iter()
                        .enumerate()
                        .map(|(i, (nx, ny, g))| uavroute::config::ManeuverSpec {
                            name: format!("m{i}"),
                            nx,
                            ny,
                            gamma_deg: g,
                        })
                        .collect();
                    specs[0].gamma_deg = 30.0; // a library must turn
                    specs
                });
                c
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// `to_yaml → parse` is the identity on valid configs, `null` Options included
    /// (a run folder's config.yaml, a resume and an export sidecar rebuild the run).
    #[test]
    fn yaml_round_trip_is_the_identity(c in valid_config()) {
        prop_assume!(c.validate().is_ok());
        let back = Config::from_yaml(&c.to_yaml(), &[]).unwrap();
        prop_assert_eq!(back, c);
    }
}

#[test]
fn grad_clip_none_survives_a_round_trip() {
    let mut c = Config::default();
    c.agent.grad_clip = None;
    let back = Config::from_yaml(&c.to_yaml(), &[]).unwrap();
    assert_eq!(
        back.agent.grad_clip, None,
        "null must not come back as the default"
    );
    let o = Config::from_yaml("", &["agent.grad_clip=~".to_string()]).unwrap();
    assert_eq!(o.agent.grad_clip, None);
}

#[test]
fn the_shipped_configs_load_and_default_yaml_is_config_default() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let default = Config::load(&root.join("configs/default.yaml"), &[]).unwrap();
    assert_eq!(
        default,
        Config::default(),
        "configs/default.yaml and Config::default() must agree"
    );
    let paper = Config::load(&root.join("configs/paper.yaml"), &[]).unwrap();
    assert_eq!(paper.agent.grad_clip, None, "the paper clips no gradient");
    assert_eq!(paper.agent.n_step, 1);
    assert_eq!(paper.reward.step_cost, 0.0);
}
