//! Putting a sample's values into the base scenario at dotted key paths
//! (`plant.calibration_error_deg[1]`, `faults.seed`, `motions[0].duration`).
//!
//! The base is the scenario as loaded and written back with every default filled in, so a
//! key the base file leaves out (its default) can still be varied. Every table and array on
//! the path must exist; the last key may be new (an optional setting), and the scenario's
//! own loader then accepts or refuses it, as it refuses a bad value.

use anyhow::{Context, Result, bail};
use toml::Value;

use crate::scenario::Scenario;

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Step {
    Key(String),
    Index(usize),
}

fn steps(path: &str) -> Result<Vec<Step>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if name.is_empty() {
            bail!("key path `{path}` has an empty key before {part:?}");
        }
        out.push(Step::Key(name.to_string()));
        while !rest.is_empty() {
            let Some(close) = rest.find(']').filter(|_| rest.starts_with('[')) else {
                bail!("key path `{path}`: {rest:?} is not an index like [1]");
            };
            let i = rest[1..close]
                .parse()
                .with_context(|| format!("key path `{path}`: index {:?}", &rest[1..close]))?;
            out.push(Step::Index(i));
            rest = &rest[close + 1..];
        }
    }
    Ok(out)
}

/// The base scenario with its defaults written out, as TOML.
pub fn base_value(base: &Scenario) -> Result<Value> {
    Value::try_from(base).context("writing the base scenario back as TOML")
}

/// Sets `path` in `doc` to `value`.
pub fn set(doc: &mut Value, path: &str, value: Value) -> Result<()> {
    let steps = steps(path)?;
    let mut at = doc;
    let mut walked = String::new();
    for (n, step) in steps.iter().enumerate() {
        let last = n + 1 == steps.len();
        at = match (step, at) {
            (Step::Key(k), Value::Table(t)) => {
                if last && !t.contains_key(k) {
                    t.insert(k.clone(), value);
                    return Ok(());
                }
                let keys: Vec<&str> = t.keys().map(String::as_str).collect();
                let keys = keys.join(", ");
                t.get_mut(k).with_context(|| {
                    format!("key path `{path}`: no `{k}` in `{walked}` (it has: {keys})")
                })?
            }
            (Step::Index(i), Value::Array(a)) => {
                let len = a.len();
                a.get_mut(*i).with_context(|| {
                    format!(
                        "key path `{path}`: index {i} is out of range for `{walked}`: allowed \
                         0 ..= {}",
                        len.saturating_sub(1)
                    )
                })?
            }
            (Step::Key(k), other) => bail!(
                "key path `{path}`: `{walked}` is a {}, not a table with `{k}`",
                other.type_str()
            ),
            (Step::Index(i), other) => bail!(
                "key path `{path}`: `{walked}` is a {}, not an array to take [{i}] of",
                other.type_str()
            ),
        };
        match step {
            Step::Key(k) if walked.is_empty() => walked = k.clone(),
            Step::Key(k) => walked = format!("{walked}.{k}"),
            Step::Index(i) => walked = format!("{walked}[{i}]"),
        }
    }
    *at = value;
    Ok(())
}

/// The scenario text of one sample: `base` with each `(key, value)` set, checked by the
/// scenario's own loader under the name `name`.
pub fn sample_text(base: &Value, name: &str, values: &[(&str, &Value)]) -> Result<String> {
    let mut doc = base.clone();
    for (key, value) in values {
        set(&mut doc, key, (*value).clone())
            .with_context(|| format!("setting `{key}` = {value}"))?;
    }
    let text = toml::to_string(&doc).context("writing the sample's scenario")?;
    let described: Vec<String> = values.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    Scenario::parse(name, &text)
        .with_context(|| format!("the scenario with {}", described.join(", ")))?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{list, shipped_dir};

    fn base(name: &str) -> Value {
        let s = Scenario::load(&shipped_dir().join(format!("{name}.toml"))).unwrap();
        base_value(&s).unwrap()
    }

    #[test]
    fn every_shipped_scenario_survives_being_written_back() {
        for f in list(&shipped_dir()).unwrap() {
            let s = Scenario::load(&f).unwrap();
            let text = toml::to_string(&base_value(&s).unwrap()).unwrap();
            assert_eq!(
                Scenario::parse(&s.name, &text).unwrap(),
                s,
                "{}",
                f.display()
            );
        }
    }

    #[test]
    fn defaults_array_entries_and_motions_can_be_set() {
        let b = base("seed_4_5_1_line_feed_forward");
        let two = Value::Float(2.0);
        let text = sample_text(
            &b,
            "x",
            &[
                ("plant.calibration_error_deg[1]", &two),
                ("motions[0].duration", &two),
                ("faults.seed", &Value::Integer(9)),
            ],
        )
        .unwrap();
        let s = Scenario::parse("x", &text).unwrap();
        assert_eq!(s.plant.calibration_error_deg, [0.0, 2.0, 0.0, 0.0, 0.0]);
        assert_eq!(s.motions[0].duration, Some(2.0));
        assert_eq!(s.faults.seed, 9);
    }

    #[test]
    fn bad_paths_and_values_are_named() {
        let b = base("seed_4_5_1_line_feed_forward");
        let one = Value::Float(1.0);
        let cases = [
            (
                "plant.calibration_error_deg[5]",
                "index 5 is out of range",
                &one,
            ),
            ("plnat.start[0]", "no `plnat` in `` (it has:", &one),
            ("mount.pedestal_height.x", "is a float, not a table", &one),
            (
                "plant.calibration_offsets",
                "unknown field `calibration_offsets`",
                &one,
            ),
            (
                "mount.pedestal_height",
                "`mount.pedestal_height` = 9 is out of range",
                &Value::Float(9.0),
            ),
        ];
        for (key, want, value) in cases {
            let e = format!("{:#}", sample_text(&b, "x", &[(key, value)]).unwrap_err());
            assert!(e.contains(want), "{key}: {e}");
        }
    }
}
