//! Scene text and `key=value` overrides, shared by the CLI (`--set`) and Python (`**kwargs`).

use crate::error::{Error, Result};

/// Parses TOML text into a table, with the parser's message (line and column) on error.
pub fn parse_toml(text: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| Error::Scene(e.to_string().trim().to_owned()))
}

/// Sets the dotted `key` (e.g. `collisions.restitution`) in `table` to `value`, which is read
/// as a TOML value (`0.8`, `"paper"`, `inf`, `[0.1, 0.2]`) or, failing that, as a bare string
/// (`paper`). Intermediate tables are created as needed. An array of tables is entered by
/// index or by the `name` of an entry: `species.1.tau` and `species.coarse.tau` set the same
/// field of a mixture's second species (docs/scenes.md).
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
    let mut steps = path.iter();
    while let Some(p) = steps.next() {
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(p);
        let entry = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let tables = matches!(&*entry, toml::Value::Array(items) if items.iter().all(toml::Value::is_table));
        if tables {
            // An array of tables: the next part names an entry, by index or by `name`. (Checked
            // first and entered here, so that the borrow ends with this branch.)
            let toml::Value::Array(items) = entry else {
                return Err(Error::Scene(format!("cannot set `{key}`: `{walked}` changed while read")));
            };
            let Some(which) = steps.next() else {
                return Err(Error::Scene(format!(
                    "cannot set `{key}`: `{walked}` is a list of tables; name one entry by index or \
                     name (`{walked}.0.FIELD`)"
                )));
            };
            let names: Vec<String> = items
                .iter()
                .map(|t| t.get("name").and_then(toml::Value::as_str).unwrap_or("").to_owned())
                .collect();
            let k = which.parse::<usize>().ok().or_else(|| names.iter().position(|n| n == which));
            let Some(toml::Value::Table(t)) = k.and_then(|k| items.get_mut(k)) else {
                return Err(Error::Scene(format!(
                    "cannot set `{key}`: `{walked}` has no entry `{which}` (indices 0..{}, names {})",
                    names.len().saturating_sub(1),
                    names.join(", ")
                )));
            };
            walked.push('.');
            walked.push_str(which);
            cur = t;
            continue;
        }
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
    fn arrays_of_tables_are_entered_by_index_or_name() {
        let text = "[[species]]\nname = \"fine\"\ncount = 10\n[[species]]\nname = \"coarse\"\ncount = 5\n";
        let mut t = parse_toml(text).expect("toml");
        apply_override(&mut t, "species.1.tau", "0.4").expect("by index");
        apply_override(&mut t, "species.fine.mass", "2.0").expect("by name");
        let sp = t["species"].as_array().expect("array");
        assert_eq!(sp[1]["tau"].as_float(), Some(0.4));
        assert_eq!(sp[0]["mass"].as_float(), Some(2.0));
        let err = apply_override(&mut t, "species.sand.tau", "1").expect_err("no such entry").to_string();
        assert!(err.contains("no entry `sand`") && err.contains("fine, coarse"), "{err}");
        let err = apply_override(&mut t, "species.tau", "1").expect_err("no entry named").to_string();
        assert!(err.contains("list of tables"), "{err}");
    }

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

    /// Changing only the tag of a tagged section leaves the old kind's fields behind; the error
    /// says how to replace the whole table, and that way works.
    #[test]
    fn changing_a_sections_kind_says_to_replace_the_table() {
        let text = "[collisions]\nmodel = \"paper\"\ntau_c = 0.1\nrestitution = 0.6\n";
        let mut t = parse_toml(text).expect("valid toml");
        apply_override(&mut t, "collisions.model", "none").expect("override");
        let err = crate::scene::Scene::from_table(t).expect_err("restitution is left").to_string();
        assert!(err.contains("`collisions.restitution`"), "{err}");
        assert!(err.contains("--set 'collisions={model=\"none\"}'"), "{err}");
        let mut t = parse_toml(text).expect("valid toml");
        apply_override(&mut t, "collisions", "{model=\"none\"}").expect("a table");
        crate::scene::Scene::from_table(t).expect("the whole table replaced");
    }
}
