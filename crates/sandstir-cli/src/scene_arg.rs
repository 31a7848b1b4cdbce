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

/// Reads the scene text in the core's lookup order ([`scene::find`]: a file, else a bundled
/// name).
pub fn scene_text(spec: &str) -> CliResult<(String, String)> {
    let stem = |s: &str| s.rsplit('/').next().unwrap_or(s).to_owned();
    match scene::find(spec) {
        Some(scene::SceneSource::File(path)) => {
            let text = std::fs::read_to_string(&path)
                .map_err(|e| input(format!("cannot read scene file `{spec}`: {e}")))?;
            let base = path.parent().map(std::path::Path::to_path_buf).unwrap_or_default();
            let text = scene::anchor_text(&text, &base);
            let stem =
                path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
            Ok((text, stem))
        }
        Some(scene::SceneSource::Bundled(name, text)) => Ok((text.to_owned(), stem(name))),
        None if Path::new(spec).exists() => Err(input(format!("scene `{spec}` is not a file"))),
        None => Err(input(scene::not_found(spec))),
    }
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
    build_edited(text, sets, seed, |_| {})
}

/// [`build`], with `edit` applied to the parsed table before the overrides.
pub fn build_edited(
    text: &str,
    sets: &[String],
    seed: Option<u64>,
    edit: impl FnOnce(&mut toml::Table),
) -> CliResult<Scene> {
    let table = table_edited(text, sets, seed, edit)?;
    Ok(Scene::from_table(table)?)
}

/// The scene table of [`build_edited`] (parsed, edited, overridden), before validation.
pub fn table_edited(
    text: &str,
    sets: &[String],
    seed: Option<u64>,
    edit: impl FnOnce(&mut toml::Table),
) -> CliResult<toml::Table> {
    let mut table = scene::parse_toml(text).map_err(Fail::from)?;
    edit(&mut table);
    for kv in sets {
        let (k, v) = split_override(kv)?;
        scene::apply_override(&mut table, k, v).map_err(|e| Fail::from(e).context(format!("--set {kv}")))?;
    }
    if let Some(s) = seed {
        let s = i64::try_from(s)
            .map_err(|_| input(format!("--seed {s} is too large: the largest seed is {}", i64::MAX)))?;
        scene::apply_override(&mut table, "run.seed", &s.to_string())?;
    }
    Ok(table)
}

/// Loads SCENE with its overrides.
pub fn load(spec: &str, sets: &[String], seed: Option<u64>) -> CliResult<Loaded> {
    let (text, stem) = scene_text(spec)?;
    let scene = build(&text, sets, seed).map_err(|e| e.context(spec))?;
    Ok(Loaded { scene, stem, overrides: sets.to_vec() })
}
