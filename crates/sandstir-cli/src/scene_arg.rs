//! Turning the SCENE argument and `--set` overrides into a validated [`Scene`].

use crate::error::{CliResult, Fail, input};
use sandstir::scene::{self, Scene};
use std::path::Path;

/// A scene as the user named it.
#[derive(Debug)]
pub struct Loaded {
    /// The validated scene (defaults filled in, overrides applied).
    pub scene: Scene,
    /// Short name for default output files (`fig1b` for `paper/fig1b`, the stem of a file).
    pub stem: String,
    /// The overrides as given, for the record.
    pub overrides: Vec<String>,
}

/// Reads the scene text: a file if `spec` names one, else a bundled scene.
pub fn scene_text(spec: &str) -> CliResult<(String, String)> {
    let path = Path::new(spec);
    if path.is_file() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| input(format!("cannot read scene file `{spec}`: {e}")))?;
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
        return Ok((text, stem));
    }
    if let Ok(text) = scene::bundled_text(spec) {
        let stem = spec.rsplit('/').next().unwrap_or(spec).to_owned();
        return Ok((text.to_owned(), stem));
    }
    let names: Vec<&str> = scene::BUNDLED.iter().map(|(n, _)| *n).collect();
    if path.exists() {
        return Err(input(format!("scene `{spec}` is not a file")));
    }
    Err(input(format!(
        "scene `{spec}` not found: no such file, and no bundled scene of that name (bundled: {})",
        names.join(", ")
    )))
}

/// Splits `key=value`.
pub fn split_override(kv: &str) -> CliResult<(&str, &str)> {
    match kv.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim(), v.trim())),
        _ => Err(input(format!("--set `{kv}`: expected KEY=VALUE, e.g. --set collisions.restitution=0.8"))),
    }
}

/// Parses `text`, applies the overrides and the seed, and validates.
pub fn build(text: &str, sets: &[String], seed: Option<u64>) -> CliResult<Scene> {
    let mut table = scene::parse_toml(text).map_err(Fail::from)?;
    for kv in sets {
        let (k, v) = split_override(kv)?;
        scene::apply_override(&mut table, k, v).map_err(|e| Fail::from(e).context(format!("--set {kv}")))?;
    }
    if let Some(s) = seed {
        let s = i64::try_from(s)
            .map_err(|_| input(format!("--seed {s} is too large: the largest seed is {}", i64::MAX)))?;
        scene::apply_override(&mut table, "run.seed", &s.to_string())?;
    }
    match Scene::from_table(table.clone()) {
        Ok(scene) => Ok(scene),
        Err(sandstir::Error::Scene(msg)) => {
            let msg = plain_types(&msg);
            Err(input(match locate(&table, &msg) {
                Some(key) => format!("scene: `{key}`: {msg}"),
                None => format!("scene: {msg}"),
            }))
        }
        Err(e) => Err(e.into()),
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

/// Loads SCENE with its overrides.
pub fn load(spec: &str, sets: &[String], seed: Option<u64>) -> CliResult<Loaded> {
    let (text, stem) = scene_text(spec)?;
    let scene = build(&text, sets, seed).map_err(|e| e.context(spec))?;
    Ok(Loaded { scene, stem, overrides: sets.to_vec() })
}
