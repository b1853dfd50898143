//! The summaries tensorboard-rs does not write: the run's config as a text summary
//! (as CleanRL logs its hyperparameters) and the HParams plugin's session-start
//! summary, so TensorBoard's TEXT and HPARAMS tabs say which config made each curve.
//! Both are the protocol buffers TensorBoard's own writers produce (plugin names
//! `text` and `hparams`).

use crate::config::Config;
use anyhow::{Context, Result};
use protobuf::well_known_types::Value;
use protobuf::{Message, RepeatedField};
use std::path::Path;
use tensorboard_proto::event::Event;
use tensorboard_proto::plugin_hparams::{HParamsPluginData, SessionStartInfo};
use tensorboard_proto::summary::{
    Summary, SummaryMetadata, SummaryMetadata_PluginData, Summary_Value,
};
use tensorboard_proto::tensor::TensorProto;
use tensorboard_proto::tensor_shape::TensorShapeProto;
use tensorboard_proto::types::DataType;

/// Tag of the config text summary.
pub const CONFIG_TAG: &str = "config";
/// Tag the HParams plugin reads its session-start info from.
pub const HPARAMS_TAG: &str = "_hparams_/session_start_info";

fn metadata(plugin: &str, content: Vec<u8>) -> SummaryMetadata {
    let mut data = SummaryMetadata_PluginData::new();
    data.set_plugin_name(plugin.into());
    data.set_content(content);
    let mut m = SummaryMetadata::new();
    m.set_plugin_data(data);
    m
}

fn summary(tag: &str, meta: SummaryMetadata, tensor: TensorProto) -> Summary {
    let mut v = Summary_Value::new();
    v.set_tag(tag.into());
    v.set_metadata(meta);
    v.set_tensor(tensor);
    let mut s = Summary::new();
    s.set_value(RepeatedField::from(vec![v]));
    s
}

fn string_tensor(bytes: Vec<u8>) -> TensorProto {
    let mut t = TensorProto::new();
    t.set_dtype(DataType::DT_STRING);
    t.set_tensor_shape(TensorShapeProto::new());
    t.set_string_val(RepeatedField::from(vec![bytes]));
    t
}

/// The config YAML as a Markdown code block (the TEXT tab renders Markdown).
pub fn config_text(cfg: &Config) -> Summary {
    let text = format!("```yaml\n{}```\n", cfg.to_yaml());
    summary(
        CONFIG_TAG,
        metadata("text", vec![]),
        string_tensor(text.into_bytes()),
    )
}

/// Every scalar leaf of the config as `section.key` (lists and maps as YAML text).
pub fn flat_hparams(cfg: &Config) -> Vec<(String, serde_yaml::Value)> {
    fn walk(prefix: &str, v: &serde_yaml::Value, out: &mut Vec<(String, serde_yaml::Value)>) {
        match v {
            serde_yaml::Value::Mapping(m) => {
                for (k, v) in m {
                    let k = k.as_str().unwrap_or_default();
                    let key = if prefix.is_empty() {
                        k.to_string()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            other => out.push((prefix.to_string(), other.clone())),
        }
    }
    let mut out = vec![];
    walk(
        "",
        &serde_yaml::to_value(cfg).expect("config serialises"),
        &mut out,
    );
    out
}

/// The HParams plugin's session-start summary: one hyperparameter per config leaf.
pub fn hparams(cfg: &Config, group: &str) -> Summary {
    let mut start = SessionStartInfo::new();
    for (k, v) in flat_hparams(cfg) {
        let mut value = Value::new();
        match &v {
            serde_yaml::Value::Bool(b) => value.set_bool_value(*b),
            serde_yaml::Value::Number(n) => value.set_number_value(n.as_f64().unwrap_or(f64::NAN)),
            serde_yaml::Value::String(s) => value.set_string_value(s.clone()),
            serde_yaml::Value::Null => value.set_string_value("null".into()),
            other => value.set_string_value(
                serde_yaml::to_string(other)
                    .unwrap_or_default()
                    .trim()
                    .to_string(),
            ),
        }
        start.mut_hparams().insert(k, value);
    }
    start.set_group_name(group.into());
    let mut data = HParamsPluginData::new();
    data.set_version(0);
    data.set_session_start_info(start);
    let content = data.write_to_bytes().expect("hparams encode");
    summary(
        HPARAMS_TAG,
        metadata("hparams", content),
        string_tensor(vec![]),
    )
}

/// On resume after a crash: rewrites every event file in `dir` without the scalars
/// logged after the checkpoint, as the CSV mirrors are truncated, so TensorBoard shows
/// each episode and gradient step once. `keep(tag, step)` decides per scalar (tags of
/// different families count different steps); events without a summary (the file
/// header) and the step-0 config summaries are kept. Records are copied byte for byte,
/// CRCs included; a torn last record (a crash mid-write) is dropped.
pub fn truncate_events(dir: &Path, keep: impl Fn(&str, u64) -> bool) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let is_events = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("events.out.tfevents."));
        if !is_events {
            continue;
        }
        let bytes =
            std::fs::read(&path).with_context(|| format!("cannot read '{}'", path.display()))?;
        let kept = kept_records(&bytes, &keep);
        if kept.len() != bytes.len() {
            crate::atomic::write(&path, &kept)?;
        }
    }
    Ok(())
}

/// The records of one event file that `keep` keeps, concatenated.
fn kept_records(bytes: &[u8], keep: &impl Fn(&str, u64) -> bool) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len());
    let mut at = 0;
    // A record: u64 length, u32 CRC of the length, the data, u32 CRC of the data.
    while at + 12 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes")) as usize;
        let end = at + 12 + len + 4;
        if end > bytes.len() {
            break;
        }
        let data = &bytes[at + 12..at + 12 + len];
        let wanted = match Event::parse_from_bytes(data) {
            Ok(e) if e.has_summary() => {
                let step = e.get_step().max(0) as u64;
                e.get_summary()
                    .get_value()
                    .iter()
                    .all(|v| step == 0 || keep(v.get_tag(), step))
            }
            Ok(_) => true,
            Err(_) => false,
        };
        if wanted {
            out.extend_from_slice(&bytes[at..end]);
        }
        at = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (tag, step) of every scalar in the event files of `dir`, in file order.
    fn scalars(dir: &Path) -> Vec<(String, u64)> {
        let mut out = vec![];
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let bytes = std::fs::read(e.path()).unwrap();
            let mut at = 0;
            while at + 12 <= bytes.len() {
                let len = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
                let ev = Event::parse_from_bytes(&bytes[at + 12..at + 12 + len]).unwrap();
                for v in ev.get_summary().get_value() {
                    out.push((v.get_tag().to_string(), ev.get_step() as u64));
                }
                at += 16 + len;
            }
        }
        out
    }

    #[test]
    fn truncating_events_keeps_each_step_once() {
        use tensorboard_rs::summary::scalar;
        use tensorboard_rs::summary_writer::FileWriter;
        let d = tempfile::tempdir().unwrap();
        {
            let mut w = FileWriter::new(d.path());
            w.add_summary(config_text(&Config::default()), 0);
            for k in 1..=10 {
                w.add_summary(scalar("episode/return", k as f32), k);
                w.add_summary(scalar("learner/loss", k as f32), 100 * k);
            }
            w.flush();
        }
        // A checkpoint at episode 6 and gradient step 300: later scalars go.
        truncate_events(d.path(), |tag, step| {
            step <= if tag.starts_with("learner/") { 300 } else { 6 }
        })
        .unwrap();
        let kept = scalars(d.path());
        let of =
            |t: &str| -> Vec<u64> { kept.iter().filter(|(n, _)| n == t).map(|p| p.1).collect() };
        assert_eq!(of("episode/return"), (1..=6).collect::<Vec<_>>());
        assert_eq!(of("learner/loss"), vec![100, 200, 300]);
        assert_eq!(of(CONFIG_TAG), vec![0], "the step-0 config is kept");
        // Truncating again changes nothing.
        let before = scalars(d.path());
        truncate_events(d.path(), |_, _| true).unwrap();
        assert_eq!(scalars(d.path()), before);
    }

    #[test]
    fn hparams_cover_every_config_leaf_with_its_value() {
        let cfg = Config::default();
        let flat = flat_hparams(&cfg);
        let get = |k: &str| flat.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
        assert_eq!(get("agent.lr").unwrap().as_f64(), Some(cfg.agent.lr));
        assert_eq!(get("replay.kind").unwrap().as_str(), Some("prioritized"));
        assert!(get("agent.hidden").is_some() && get("seed").is_some());
        let s = hparams(&cfg, "g");
        let v = &s.get_value()[0];
        assert_eq!(v.get_tag(), HPARAMS_TAG);
        let data =
            HParamsPluginData::parse_from_bytes(v.get_metadata().get_plugin_data().get_content())
                .unwrap();
        let h = data.get_session_start_info().get_hparams();
        assert_eq!(h.len(), flat.len());
        assert_eq!(h["agent.lr"].get_number_value(), cfg.agent.lr);
    }
}
