//! Why a scenario does not fit the schema, said at the field.
//!
//! Plugin tables are internally tagged (`type = "…"`): serde buffers such a table before
//! it knows its type, and then reports an error inside it without the key and at the
//! table's header. This module finds the key generically, from the registry alone:
//!
//! * every `type` name of the file that no registered plugin carries is listed at once
//!   ([`unknown_plugins`]), with the closest registered names and the crates that
//!   contributed plugins to this binary;
//! * a plugin table that does not deserialise is compared with the registered example of
//!   its type ([`PluginEntry::example`]): the user's fields are put into the example one
//!   at a time, and the first that fails alone is the culprit ([`find_culprit`]),
//!   followed into tables and lists as far as it still fails alone.

use serde_json::{Map, Value};

use crate::integrator::IntegratorSpec;
use crate::registry::{
    plugins, ControllerPlugin, PlantPlugin, PluginEntry, PluginKind, ReferencePlugin, SignalPlugin,
};

/// One problem of a scenario document, at a key path.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// The key path (`controller.state_weights`, `disturbances.matched[0].amplitude`);
    /// for a missing field, the path it would have.
    pub key: String,
    /// What is wrong with the value there.
    pub message: String,
    /// Whether the key is absent from the file (a missing field): its place is then its
    /// table's.
    pub absent: bool,
}

/// A plugin name of the file that no registered plugin of its role carries.
#[derive(Clone, Debug, PartialEq)]
pub struct UnknownPlugin {
    /// The key path of its `type` (`controller.type`, `disturbances.matched[0].type`).
    pub key: String,
    /// The name written in the file.
    pub name: String,
    /// The roles the slot accepts.
    pub kinds: Vec<PluginKind>,
    /// Registered names of those roles, closest first.
    pub closest: Vec<&'static str>,
    /// Whether the closest name is near enough to be a typo of it.
    pub typo: bool,
}

/// The scenario document as a JSON value (TOML converted), or `None` when the text does
/// not parse at all (the parser's message says where).
pub fn document(text: &str, format: crate::scenario::Format) -> Option<Value> {
    match format {
        crate::scenario::Format::Toml => {
            serde_json::to_value(toml::from_str::<toml::Table>(text).ok()?).ok()
        }
        crate::scenario::Format::Json => serde_json::from_str(text).ok(),
    }
}

/// Deserialises `value` as a plugin of `kind`: the deserialiser's message on failure.
///
/// # Errors
/// The message, without a position (a JSON value has none).
pub fn deserialize_as(kind: PluginKind, value: &Value) -> Result<(), String> {
    fn go<T: serde::de::DeserializeOwned>(value: &Value) -> Result<(), String> {
        serde_json::from_value::<T>(value.clone())
            .map(drop)
            .map_err(|e| e.to_string())
    }
    match kind {
        PluginKind::Plant => go::<Box<dyn PlantPlugin>>(value),
        PluginKind::Controller => go::<Box<dyn ControllerPlugin>>(value),
        PluginKind::Integrator => go::<IntegratorSpec>(value),
        PluginKind::Reference => go::<Box<dyn ReferencePlugin>>(value),
        PluginKind::Disturbance => go::<Box<dyn SignalPlugin>>(value),
        PluginKind::SwitchingLaw => go::<ismh::SwitchingFunction<f64>>(value),
        PluginKind::Discontinuities => go::<ismh::Discontinuities>(value),
    }
}

/// The plugin tables of a scenario document: (key path, role, value).
pub fn plugin_sections(doc: &Value) -> Vec<(String, PluginKind, &Value)> {
    let mut sections = Vec::new();
    for (key, kind) in [
        ("plant", PluginKind::Plant),
        ("controller", PluginKind::Controller),
        ("integrator", PluginKind::Integrator),
        ("reference", PluginKind::Reference),
    ] {
        if let Some(v) = doc.get(key) {
            sections.push((key.to_string(), kind, v));
        }
    }
    for channel in ["matched", "unmatched"] {
        if let Some(Value::Array(items)) = doc.get("disturbances").and_then(|d| d.get(channel)) {
            for (i, v) in items.iter().enumerate() {
                sections.push((
                    format!("disturbances.{channel}[{i}]"),
                    PluginKind::Disturbance,
                    v,
                ));
            }
        }
    }
    sections
}

fn entry(kind: PluginKind, name: &str) -> Option<&'static PluginEntry> {
    plugins()
        .into_iter()
        .find(|e| e.kind == kind && e.name == name)
}

fn type_of(v: &Value) -> Option<&str> {
    v.get("type").and_then(Value::as_str)
}

/// The roles of the plugins registered under `name`.
fn kinds_named(name: &str) -> Vec<PluginKind> {
    let mut kinds: Vec<PluginKind> = plugins()
        .into_iter()
        .filter(|e| e.name == name)
        .map(|e| e.kind)
        .collect();
    kinds.dedup();
    kinds
}

/// Levenshtein distance, by characters.
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let next = (diagonal + usize::from(ca != *cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diagonal = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

fn unknown(key: String, name: &str, kinds: Vec<PluginKind>) -> UnknownPlugin {
    let mut names: Vec<&'static str> = plugins()
        .into_iter()
        .filter(|e| kinds.contains(&e.kind))
        .map(|e| e.name)
        .collect();
    names.sort_unstable();
    names.dedup();
    let lower = name.to_lowercase();
    names.sort_by_key(|n| distance(&lower, n));
    let typo = names.first().is_some_and(|n| {
        let d = distance(&lower, n);
        // A name that merely extends a registered one (`flexible_joint_with_friction`)
        // is another plugin, not a typo.
        d <= 2.max(n.chars().count() / 4)
    });
    names.truncate(if typo { 3 } else { names.len() });
    UnknownPlugin {
        key,
        name: name.to_string(),
        kinds,
        closest: names,
        typo,
    }
}

/// The plugin slots inside a registered plugin's table: a field whose value in the
/// example is a plugin table (or a list of them) holds plugins of that table's roles.
fn nested_unknowns(path: &str, user: &Value, example: &Value, out: &mut Vec<UnknownPlugin>) {
    let (Some(fields), Some(example)) = (user.as_object(), example.as_object()) else {
        return;
    };
    for (field, value) in fields {
        let Some(slot) = example.get(field) else {
            continue;
        };
        let pairs: Vec<(String, &Value, &Value)> = match (value, slot) {
            (Value::Array(items), Value::Array(slots)) => match slots.first() {
                Some(s) => items
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (format!("{path}.{field}[{i}]"), v, s))
                    .collect(),
                None => Vec::new(),
            },
            _ => vec![(format!("{path}.{field}"), value, slot)],
        };
        for (key, value, slot) in pairs {
            let (Some(name), Some(slot_name)) = (type_of(value), type_of(slot)) else {
                continue;
            };
            let kinds = kinds_named(slot_name);
            if kinds.is_empty() {
                continue;
            }
            match kinds
                .iter()
                .find_map(|k| entry(*k, name))
                .and_then(|e| (e.example)().ok())
            {
                Some(inner) => nested_unknowns(&key, value, &inner, out),
                None => out.push(unknown(format!("{key}.type"), name, kinds)),
            }
        }
    }
}

/// Every `type` name of the document that no registered plugin of its slot's role
/// carries, in the order of the file's sections.
pub fn unknown_plugins(doc: &Value) -> Vec<UnknownPlugin> {
    let mut out = Vec::new();
    for (path, kind, value) in plugin_sections(doc) {
        let Some(name) = type_of(value) else {
            continue;
        };
        match entry(kind, name).and_then(|e| (e.example)().ok()) {
            Some(example) => nested_unknowns(&path, value, &example, &mut out),
            None => out.push(unknown(format!("{path}.type"), name, vec![kind])),
        }
    }
    out
}

/// The crates that contributed plugins to this binary, with how many each.
pub fn contributing_crates() -> Vec<(&'static str, usize)> {
    let mut crates: Vec<(&'static str, usize)> = Vec::new();
    for e in plugins() {
        match crates.iter_mut().find(|(c, _)| *c == e.crate_name) {
            Some((_, n)) => *n += 1,
            None => crates.push((e.crate_name, 1)),
        }
    }
    crates.sort_unstable();
    crates
}

fn join(field: &str, rest: &str) -> String {
    if rest.is_empty() {
        field.to_string()
    } else if rest.starts_with('[') {
        format!("{field}{rest}")
    } else {
        format!("{field}.{rest}")
    }
}

fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "a table",
    }
}

/// The first part of `user` that fails `check` alone when put into `base` (a value that
/// passes `check`): its relative path (`gamma`, `state_weights[2]`, `switching.width`),
/// the message, and whether it is a field missing from `user`. A `user` table of
/// another `type` than `base` is compared with the registered example of its type.
///
/// `None` when every part passes alone (the failure is a combination, or `user` has
/// another shape than `base`).
pub fn find_culprit(
    check: &dyn Fn(&Value) -> Result<(), String>,
    base: &Value,
    user: &Value,
) -> Option<(String, String, bool)> {
    match (base, user) {
        (Value::Object(b), Value::Object(u)) => {
            let retyped;
            let b = match (type_of(base), type_of(user)) {
                (Some(have), Some(want)) if have != want => {
                    let fits = plugins()
                        .into_iter()
                        .filter(|e| e.name == want)
                        .find_map(|e| {
                            let example = (e.example)().ok()?;
                            check(&example).is_ok().then_some(example)
                        });
                    match fits {
                        Some(Value::Object(example)) => {
                            retyped = example;
                            &retyped
                        }
                        _ => return None,
                    }
                }
                _ => b,
            };
            for (field, value) in u {
                if field == "type" {
                    continue;
                }
                let with = |v: &Value| {
                    let mut c: Map<String, Value> = b.clone();
                    c.insert(field.clone(), v.clone());
                    Value::Object(c)
                };
                if let Err(message) = check(&with(value)) {
                    if let Some(inner) = b.get(field) {
                        let inner_check = |v: &Value| check(&with(v));
                        if let Some((rest, m, absent)) = find_culprit(&inner_check, inner, value) {
                            return Some((join(field, &rest), m, absent));
                        }
                        let (want, got) = (kind_of(inner), kind_of(value));
                        if want != got && !inner.is_null() {
                            return Some((
                                field.clone(),
                                format!(
                                    "{message} (it must be {want}, for example {inner}, not {got})"
                                ),
                                false,
                            ));
                        }
                    }
                    return Some((field.clone(), message, false));
                }
            }
            for field in b.keys().filter(|k| !u.contains_key(*k)) {
                let mut c = b.clone();
                c.remove(field);
                if let Err(message) = check(&Value::Object(c)) {
                    // A table whose fields depend on each other (a law given by either of
                    // two sets of fields) fails as a whole, not for one missing field: when
                    // its own message is another, that one says why.
                    if let Err(own) = check(user) {
                        if own != message && !own.contains("missing field") {
                            return Some((String::new(), own, false));
                        }
                    }
                    return Some((field.clone(), message, true));
                }
            }
            None
        }
        (Value::Array(b), Value::Array(u)) if b.len() == u.len() => {
            for (i, value) in u.iter().enumerate() {
                let with = |v: &Value| {
                    let mut c = b.clone();
                    c[i] = v.clone();
                    Value::Array(c)
                };
                if let Err(message) = check(&with(value)) {
                    let inner_check = |v: &Value| check(&with(v));
                    let index = format!("[{i}]");
                    return Some(match find_culprit(&inner_check, &b[i], value) {
                        Some((rest, m, absent)) => (join(&index, &rest), m, absent),
                        None => (index, message, false),
                    });
                }
            }
            None
        }
        _ => None,
    }
}

/// The first plugin table of the document that does not deserialise, with the field
/// that makes it fail ([`find_culprit`] against the registered example of its type).
/// `None` when every plugin table deserialises alone (the problem is elsewhere) or a
/// `type` is unknown ([`unknown_plugins`]).
pub fn plugin_finding(doc: &Value) -> Option<Finding> {
    for (path, kind, value) in plugin_sections(doc) {
        let Err(message) = deserialize_as(kind, value) else {
            continue;
        };
        let check = |v: &Value| deserialize_as(kind, v);
        let example = type_of(value)
            .and_then(|name| entry(kind, name))
            .and_then(|e| (e.example)().ok());
        let found = example.and_then(|example| find_culprit(&check, &example, value));
        return Some(match found {
            Some((rest, message, absent)) => Finding {
                key: join(&path, &rest),
                message,
                absent,
            },
            None => Finding {
                key: path,
                message,
                absent: false,
            },
        });
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn distance_counts_edits() {
        assert_eq!(distance("kitten", "sitting"), 3);
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("ismh_fjr", "ismh_fjr"), 0);
    }

    #[test]
    fn the_culprit_is_the_field_that_fails_alone() {
        // A checker that wants {a: number, b: [number; 2]}.
        let check = |v: &Value| -> Result<(), String> {
            let ok = v.get("a").is_some_and(Value::is_number)
                && v.get("b")
                    .and_then(Value::as_array)
                    .is_some_and(|b| b.len() == 2 && b.iter().all(Value::is_number))
                && v.as_object().is_some_and(|o| o.len() == 2);
            if ok {
                Ok(())
            } else {
                Err("bad".into())
            }
        };
        let base = json!({"a": 1.0, "b": [1.0, 2.0]});
        let user = json!({"a": 3.0, "b": [1.0, "x"]});
        assert_eq!(
            find_culprit(&check, &base, &user),
            Some(("b[1]".into(), "bad".into(), false))
        );
        let user = json!({"a": 3.0, "b": [1.0, 2.0, 3.0]});
        assert_eq!(
            find_culprit(&check, &base, &user).map(|c| c.0),
            Some("b".into())
        );
        let user = json!({"a": 3.0});
        assert_eq!(
            find_culprit(&check, &base, &user),
            Some(("b".into(), "bad".into(), true))
        );
        let user = json!({"a": 3.0, "b": [1.0, 2.0], "c": 0});
        assert_eq!(
            find_culprit(&check, &base, &user).map(|c| c.0),
            Some("c".into())
        );
    }
}
