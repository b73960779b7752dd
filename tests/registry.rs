//! The plugin registry: every built-in name is registered, and every plugin round-trips
//! through its typetag trait object unchanged.

use ismh::SwitchingFunction;
use ismh_suite::scenario::registry::{
    plugins, ControllerPlugin, PlantPlugin, PluginKind, ReferencePlugin, SignalPlugin,
};
use serde_json::Value;

const BUILT_INS: &[(PluginKind, &str)] = &[
    (PluginKind::Plant, "flexible_joint"),
    (PluginKind::Controller, "ismh_fjr"),
    (PluginKind::Controller, "cao_xu_fjr"),
    (PluginKind::Integrator, "euler"),
    (PluginKind::Integrator, "rk4"),
    (PluginKind::Integrator, "dp5"),
    (PluginKind::Integrator, "dopri5"),
    (PluginKind::Reference, "constant"),
    (PluginKind::Reference, "sine"),
    (PluginKind::Reference, "sum_of_sines"),
    (PluginKind::Disturbance, "zero"),
    (PluginKind::Disturbance, "constant"),
    (PluginKind::Disturbance, "sine"),
    (PluginKind::Disturbance, "square"),
    (PluginKind::Disturbance, "step"),
    (PluginKind::Disturbance, "sum"),
    (PluginKind::SwitchingLaw, "sign"),
    (PluginKind::SwitchingLaw, "unit_vector"),
    (PluginKind::SwitchingLaw, "saturation"),
    (PluginKind::SwitchingLaw, "tanh"),
    (PluginKind::SwitchingLaw, "paper_literal_sign_of_s"),
    (PluginKind::SwitchingLaw, "implicit_sign"),
    (PluginKind::SwitchingLaw, "implicit_unit_vector"),
    (PluginKind::SwitchingLaw, "super_twisting"),
    (PluginKind::Discontinuities, "auto"),
    (PluginKind::Discontinuities, "none"),
    (PluginKind::Discontinuities, "events"),
    (PluginKind::Discontinuities, "filippov"),
];

#[test]
fn every_built_in_name_is_registered() {
    let all = plugins();
    for (kind, name) in BUILT_INS {
        assert!(
            all.iter().any(|e| e.kind == *kind && e.name == *name),
            "{kind:?} `{name}` is not registered"
        );
    }
    // Names are unique within a role.
    for (i, a) in all.iter().enumerate() {
        for b in &all[i + 1..] {
            assert!(
                !(a.kind == b.kind && a.name == b.name),
                "duplicate {}",
                a.name
            );
        }
    }
}

/// Every switching law a shipped scenario file names is registered: a file's law that the
/// registry lacks would get an "unknown plugin" message for any mistake in its table.
#[test]
fn every_switching_law_of_the_shipped_scenarios_is_registered() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let all = plugins();
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let doc: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let law = doc
            .get("controller")
            .and_then(|c| c.get("switching"))
            .and_then(|s| s.get("type"))
            .and_then(|t| t.as_str());
        if let Some(name) = law {
            seen += 1;
            assert!(
                all.iter()
                    .any(|e| e.kind == PluginKind::SwitchingLaw && e.name == name),
                "{}: switching law `{name}` is not registered",
                path.display()
            );
        }
    }
    assert!(seen > 5, "only {seen} scenario files name a switching law");
}

fn round_trip<T>(value: &Value) -> Value
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let loaded: T = serde_json::from_value(value.clone()).unwrap();
    serde_json::to_value(&loaded).unwrap()
}

#[test]
fn every_plugin_round_trips_through_its_trait_object() {
    let all = plugins();
    assert!(all.len() >= BUILT_INS.len());
    for entry in all {
        let example = (entry.example)().unwrap();
        if entry.kind == PluginKind::Discontinuities {
            // A plain string in files: the name itself.
            assert_eq!(example, Value::from(entry.name));
            assert_eq!(round_trip::<ismh::Discontinuities>(&example), example);
            continue;
        }
        // The listing's name is the name the file format uses.
        assert_eq!(example["type"], Value::from(entry.name), "{}", entry.name);
        let back = match entry.kind {
            PluginKind::Plant => round_trip::<Box<dyn PlantPlugin>>(&example),
            PluginKind::Controller => round_trip::<Box<dyn ControllerPlugin>>(&example),
            PluginKind::Integrator => {
                round_trip::<ismh_suite::scenario::integrator::IntegratorSpec>(&example)
            }
            PluginKind::Reference => round_trip::<Box<dyn ReferencePlugin>>(&example),
            PluginKind::Disturbance => round_trip::<Box<dyn SignalPlugin>>(&example),
            PluginKind::SwitchingLaw => round_trip::<SwitchingFunction<f64>>(&example),
            PluginKind::Discontinuities => unreachable!("handled above"),
        };
        assert_eq!(back, example, "{:?} {}", entry.kind, entry.name);
        // And through TOML, the primary file format (as a table under a key; TOML has no
        // null, so absent optional fields are simply left out).
        if entry.kind != PluginKind::SwitchingLaw {
            let wrapped = serde_json::json!({ "x": without_nulls(example) });
            let text = toml::to_string(&wrapped).unwrap();
            let parsed: toml::Table = toml::from_str(&text).unwrap();
            assert_eq!(
                serde_json::to_value(&parsed).unwrap(),
                wrapped,
                "{}",
                entry.name
            );
        }
    }
}

fn without_nulls(v: Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.into_iter()
                .filter(|(_, v)| !v.is_null())
                .map(|(k, v)| (k, without_nulls(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.into_iter().map(without_nulls).collect()),
        other => other,
    }
}

#[test]
fn unknown_plugin_names_list_the_known_ones() {
    let err = serde_json::from_value::<Box<dyn PlantPlugin>>(serde_json::json!({"type": "fjr"}))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("fjr") && err.contains("flexible_joint"),
        "{err}"
    );
}

/// A controller declares the plant family it was designed for: the cart–pole design on
/// the flexible-joint robot (same dimensions, other equations) is refused before it runs,
/// while a plant of the family with other parameters — the varying-stiffness robot under
/// the paper's iSMH, a nominal design against a perturbed plant — is accepted.
#[test]
fn controllers_refuse_plants_of_another_family() {
    use ismh_suite::scenario::scenario::{Format, Scenario};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let read = |name: &str| std::fs::read_to_string(root.join("scenarios").join(name)).unwrap();
    let fjr_plant =
        "[plant]\ntype = \"flexible_joint\"\nm = 1.0001\nk = 100.0\nJ = 0.02\ng = 9.81\n";

    let cart_pole = read("cart_pole_ismh.toml");
    let start = cart_pole.find("[plant]").unwrap();
    let end = start + cart_pole[start..].find("\n[").unwrap() + 1;
    let mixed = format!("{}{fjr_plant}{}", &cart_pole[..start], &cart_pole[end..]);
    let path = std::path::Path::new("mixed.toml");
    let err = Scenario::parse(&mixed, Format::Toml, path)
        .unwrap()
        .check()
        .unwrap_err()
        .to_string();
    assert!(err.contains("`cart_pole` family"), "{err}");
    assert!(err.contains("`flexible_joint` family"), "{err}");

    let ismh = read("paper_sim1_ismh.toml");
    let varying = read("fjr_varying_stiffness.toml");
    let plant_of = |text: &str| {
        let start = text.find("[plant]").unwrap();
        let end = start + text[start..].find("\n[").unwrap() + 1;
        (start, end, text[start..end].to_string())
    };
    let (start, end, _) = plant_of(&ismh);
    let (_, _, varying_plant) = plant_of(&varying);
    let perturbed = format!("{}{varying_plant}{}", &ismh[..start], &ismh[end..]);
    Scenario::parse(&perturbed, Format::Toml, path)
        .unwrap()
        .check()
        .unwrap();
}
