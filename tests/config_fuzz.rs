//! Property test: whatever YAML a user writes, the loader answers Ok or a ConfigError,
//! never a panic.

use proptest::prelude::*;
use uavroute::Config;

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

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn structured_documents_never_panic(doc in document()) {
        let _ = Config::from_yaml(&doc, &[]);
    }

    #[test]
    fn arbitrary_text_never_panics(doc in "\\PC{0,200}") {
        let _ = Config::from_yaml(&doc, &[]);
    }

    #[test]
    fn arbitrary_overrides_never_panic(key in "[a-z_.]{0,20}", value in "\\PC{0,20}") {
        let _ = Config::from_yaml("", &[format!("{key}={value}")]);
    }
}
