//! Finding and validating a scene: the one lookup order and the one set of field-naming errors
//! that the CLI, the Python package and the sweeps share.
//!
//! **Lookup order.** A SCENE argument names a file if a file of that name exists, and a
//! bundled scene otherwise: a scene file of the user's shadows a bundled name, never the other
//! way round.

use super::{BUNDLED, Scene, bundled_text};
use std::path::{Path, PathBuf};

/// Where a scene argument points.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneSource {
    /// A scene file.
    File(PathBuf),
    /// A bundled scene: its name and text.
    Bundled(&'static str, &'static str),
}

/// Resolves a scene argument in the documented order (a file, else a bundled name); `None` if
/// it is neither.
pub fn find(spec: &str) -> Option<SceneSource> {
    let path = Path::new(spec);
    if path.is_file() {
        return Some(SceneSource::File(path.to_owned()));
    }
    BUNDLED
        .iter()
        .find(|(n, _)| *n == spec)
        .and_then(|(n, _)| bundled_text(n).ok().map(|t| SceneSource::Bundled(n, t)))
}

/// Makes a gridded flow's relative `flow.file` relative to `base`, the folder of the scene file
/// it was written in (a scene names its field file as an include names a file: from where the
/// scene lives, not from where the command runs). Other scenes are left as they are.
pub fn anchor_paths(table: &mut toml::Table, base: &Path) {
    let Some(flow) = table.get_mut("flow").and_then(|f| f.as_table_mut()) else { return };
    if flow.get("kind").and_then(|k| k.as_str()) != Some("gridded") {
        return;
    }
    if let Some(toml::Value::String(file)) = flow.get_mut("file")
        && !file.is_empty()
        && Path::new(file.as_str()).is_relative()
    {
        let joined = base.join(file.as_str());
        // Absolute, so that a run continued from another folder finds the same file.
        let path = std::path::absolute(&joined).unwrap_or(joined);
        *file = path.to_string_lossy().into_owned();
    }
}

/// [`anchor_paths`] on scene text: the text unchanged when it names no relative field file (or
/// does not parse, which the caller reports).
pub fn anchor_text(text: &str, base: &Path) -> String {
    let Ok(mut table) = text.parse::<toml::Table>() else { return text.to_owned() };
    let before = table.clone();
    anchor_paths(&mut table, base);
    if table == before {
        text.to_owned()
    } else {
        toml::to_string(&table).unwrap_or_else(|_| text.to_owned())
    }
}

/// The message for a scene argument that is neither a file nor a bundled name.
pub fn not_found(spec: &str) -> String {
    let names: Vec<&str> = BUNDLED.iter().map(|(n, _)| *n).collect();
    format!(
        "scene `{spec}` not found: no such file, and no bundled scene of that name (bundled: {})",
        names.join(", ")
    )
}

/// A serde message about `table`, in the words of a scene file and naming the key:
/// "`drag.tau`: invalid type: string \"x\", expected a number".
pub(super) fn name_the_key(table: &toml::Table, msg: &str) -> String {
    let msg = plain_types(msg);
    match locate(table, &msg) {
        Some(key) => format!("`{key}`: {msg}{}", tag_hint(table, &key, &msg)),
        None => msg,
    }
}

/// For a field unknown to the chosen kind of a tagged section (`[flow]` by `kind`,
/// `[collisions]` by `model`): how to change the kind, since the other kind's fields stay
/// behind when only the tag is overridden (`--set collisions.model=none`).
fn tag_hint(table: &toml::Table, key: &str, msg: &str) -> String {
    let Some((section, _)) = key.split_once('.') else { return String::new() };
    let tag = match section {
        "flow" => "kind",
        "collisions" => "model",
        _ => return String::new(),
    };
    let value = table.get(section).and_then(|s| s.get(tag)).and_then(|v| v.as_str());
    match value {
        // Not for a near-miss of a field this kind has: "did you mean" says it better.
        Some(v) if msg.starts_with("unknown field") && super::overrides::suggest(msg) == msg => format!(
            "; its fields depend on {section}.{tag} (here \"{v}\"): to change {section}.{tag}, \
             replace the whole table, e.g. --set '{section}={{{tag}=\"{v}\"}}'"
        ),
        _ => String::new(),
    }
}

/// The dotted key a type or unknown-field error is about. serde's message names the expected
/// type but not the key; deserialising the same table from TOML text gives the error a span,
/// and the span's line names the key and its section. (For the tagged sections, `[flow]` and
/// `[collisions]`, the span covers the whole section; an unknown field is then named from the
/// message.)
fn locate(table: &toml::Table, msg: &str) -> Option<String> {
    let text = toml::to_string(table).ok()?;
    let err = toml::from_str::<Scene>(&text).err()?;
    let span = err.span()?;
    let start = text[..span.start.min(text.len())].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next()?.trim();
    let unknown = msg.strip_prefix("unknown field `").and_then(|r| r.split('`').next());
    let unbracket = |l: &str| l.trim_matches(|c| c == '[' || c == ']').to_owned();
    if line.starts_with('[') {
        let section = unbracket(line);
        return Some(match unknown {
            Some(f) => format!("{section}.{f}"),
            None => format!("[{section}]"),
        });
    }
    let key = line.split('=').next()?.trim().trim_matches('"');
    match text[..start].lines().rev().find(|l| l.starts_with('[')) {
        Some(sec) => Some(format!("{}.{key}", unbracket(sec.trim()))),
        None => Some(key.to_owned()),
    }
}

/// Rust type names in serde messages, in the words of a scene file.
fn plain_types(msg: &str) -> String {
    let mut m = msg.to_owned();
    for (rust, plain) in [
        ("expected usize", "expected a whole number >= 0"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected f64", "expected a number"),
        ("expected a boolean", "expected true or false"),
    ] {
        m = m.replace(rust, plain);
    }
    if let Some(k) = m.find("expected struct ") {
        m.replace_range(k.., "expected a [section] table");
    }
    m
}
