//! docs/foxglove_layout.json opens the view's channels: every topic it
//! names is one the view serves, every channel is shown by some panel
//! (/tf places them in the 3D panel), and every configured panel is in
//! the layout tree.

use std::collections::BTreeSet;

use serde_json::Value;

fn layout() -> Value {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/foxglove_layout.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Topics the panels' configs name.
fn named_topics(v: &Value, into: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("imageTopic" | "calibrationTopic" | "topicToRender", Value::String(s)) => {
                        into.insert(s.clone());
                    }
                    ("value", Value::String(s)) if s.starts_with('/') => {
                        into.insert(s.split('.').next().unwrap().to_string());
                    }
                    ("topics", Value::Object(t)) => into.extend(t.keys().cloned()),
                    _ => named_topics(x, into),
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| named_topics(x, into)),
        _ => {}
    }
}

fn panels_in_tree(v: &Value, into: &mut BTreeSet<String>) {
    match v {
        Value::String(s) => {
            into.insert(s.clone());
        }
        Value::Object(m) => {
            for k in ["first", "second"] {
                if let Some(x) = m.get(k) {
                    panels_in_tree(x, into);
                }
            }
        }
        _ => {}
    }
}

#[test]
fn the_layout_shows_every_channel_and_only_those() {
    let l = layout();
    let mut named = BTreeSet::new();
    named_topics(&l["configById"], &mut named);
    let served: BTreeSet<String> = scoop_view::channels::ALL
        .iter()
        .map(|(t, _)| t.to_string())
        .collect();
    let unknown: Vec<&String> = named.difference(&served).collect();
    assert!(
        unknown.is_empty(),
        "the layout names topics the view lacks: {unknown:?}"
    );
    let unshown: Vec<&String> = served
        .difference(&named)
        .filter(|t| t.as_str() != scoop_view::channels::TF)
        .collect();
    assert!(unshown.is_empty(), "channels no panel shows: {unshown:?}");

    let configured: BTreeSet<String> = l["configById"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    let mut placed = BTreeSet::new();
    panels_in_tree(&l["layout"], &mut placed);
    assert_eq!(
        configured, placed,
        "panels configured against panels placed"
    );
}
