//! Scene text and `key=value` overrides, shared by the CLI (`--set`) and Python (`**kwargs`).

use crate::error::{Error, Result};

/// Parses TOML text into a table, with the parser's message (line and column) on error.
pub fn parse_toml(text: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| Error::Scene(e.to_string().trim().to_owned()))
}

/// Sets the dotted `key` (e.g. `collisions.restitution`) in `table` to `value`, which is read
/// as a TOML value (`0.8`, `"paper"`, `inf`, `[0.1, 0.2]`) or, failing that, as a bare string
/// (`paper`). Intermediate tables are created as needed.
pub fn apply_override(table: &mut toml::Table, key: &str, value: &str) -> Result<()> {
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(Error::Scene(format!("override key `{key}` is not of the form section.field")));
    }
    let parsed = match format!("v = {value}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(value.to_owned())),
        Err(_) => toml::Value::String(value.to_owned()),
    };
    let (last, path) = parts.split_last().ok_or_else(|| Error::Scene("empty override key".into()))?;
    let mut cur = table;
    let mut walked = String::new();
    for p in path {
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(p);
        let entry = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match entry {
            toml::Value::Table(t) => t,
            other => {
                return Err(Error::Scene(format!(
                    "cannot set `{key}`: `{walked}` is a {}, not a section",
                    other.type_str()
                )));
            }
        };
    }
    cur.insert(last.to_string(), parsed);
    Ok(())
}

/// Adds "did you mean ...?" to serde's "unknown field `x`, expected one of `a`, `b`" messages.
pub(super) fn suggest(message: &str) -> String {
    let Some(rest) = message
        .strip_prefix("unknown field `")
        .or_else(|| message.find("unknown field `").map(|k| &message[k + "unknown field `".len()..]))
    else {
        return message.to_owned();
    };
    let Some(end) = rest.find('`') else { return message.to_owned() };
    let bad = &rest[..end];
    let candidates: Vec<&str> = rest[end..].split('`').skip(2).step_by(2).collect();
    let best = candidates.iter().min_by_key(|c| edit_distance(bad, c));
    match best {
        Some(b) if edit_distance(bad, b) <= (bad.len().max(2) / 2).max(2) => {
            format!("{message} (did you mean `{b}`?)")
        }
        _ => message.to_owned(),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_parse_values_and_create_sections() {
        let mut t = parse_toml("[collisions]\nmodel = \"paper\"\ntau_c = 0.1\n").expect("valid toml");
        apply_override(&mut t, "collisions.restitution", "0.8").expect("override");
        apply_override(&mut t, "drag.tau", "inf").expect("override");
        apply_override(&mut t, "flow.kind", "cellular").expect("override");
        assert_eq!(t["collisions"]["restitution"].as_float(), Some(0.8));
        assert_eq!(t["drag"]["tau"].as_float(), Some(f64::INFINITY));
        assert_eq!(t["flow"]["kind"].as_str(), Some("cellular"));
        let err = apply_override(&mut t, "collisions.model.x", "1").expect_err("not a table");
        assert!(err.to_string().contains("`collisions.model` is a string"));
    }

    #[test]
    fn suggestions_pick_the_nearest_key() {
        let m = suggest("unknown field `restitutoin`, expected one of `tau_c`, `restitution`, `radius`");
        assert!(m.ends_with("(did you mean `restitution`?)"), "{m}");
        let m = suggest("unknown field `zzzzzzzz`, expected `tau`");
        assert!(!m.contains("did you mean"));
    }
}
