//! `docs/scenes.md` documents every scene field: each key of the serialised scene, for every
//! flow kind and collision model (with every optional field set), must appear in it as
//! `` `name` `` under its `[section]` heading.

use sandstir::scene::Scene;

const VARIANTS: [&str; 6] = [
    "",
    "[flow]\nkind = \"cellular\"\n",
    "[flow]\nkind = \"uniform\"\n",
    "[flow]\nkind = \"still\"\n[collisions]\nmodel = \"paper\"\ntau_c = 0.1\ntc = 0.01\n",
    "[collisions]\nmodel = \"hard-disk\"\ntau_c = 0.1\nreference_temperature = 1.0\ntc = 0.01\n",
    "[collisions]\nmodel = \"maxwell\"\ntau_c = 0.1\ntc = 0.01\n",
];

fn section_of<'a>(doc: &'a str, section: &str) -> &'a str {
    let head = if section.is_empty() { "## Top level".to_owned() } else { format!("## `[{section}]`") };
    let Some(start) = doc.find(&head) else { return "" };
    let rest = &doc[start + head.len()..];
    &rest[..rest.find("\n## ").unwrap_or(rest.len())]
}

#[test]
fn every_scene_field_is_documented_in_its_section() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/scenes.md"))
        .expect("docs/scenes.md");
    let mut checked = 0;
    for text in VARIANTS {
        let scene = Scene::from_toml(text).expect("valid variant");
        let value = toml::Value::try_from(&scene).expect("serialises");
        let toml::Value::Table(top) = value else { panic!("scene is a table") };
        for (key, v) in &top {
            match v {
                toml::Value::Table(fields) => {
                    let body = section_of(&doc, key);
                    assert!(!body.is_empty(), "docs/scenes.md has no section for [{key}]");
                    for field in fields.keys() {
                        assert!(body.contains(&format!("`{field}`")), "[{key}] {field} is not documented");
                        checked += 1;
                    }
                }
                _ => {
                    assert!(section_of(&doc, "").contains(&format!("`{key}`")), "{key} is not documented");
                    checked += 1;
                }
            }
        }
    }
    // The check itself must bite: a made-up field is not found.
    assert!(!section_of(&doc, "drag").contains("`not_a_field`"));
    assert!(checked > 40, "only {checked} fields checked");
}
