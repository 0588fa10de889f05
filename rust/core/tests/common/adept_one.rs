//! The Adept One of `python/peginsert/data/adept_one.toml`, the package's embedded robot, read at
//! compile time: the one definition of the default robot that the unit tests
//! (`src/model.rs`), the integration tests (`tests/common`) and the bench include with
//! `#[path]`. The including module brings `ScaraParams` into scope.

use super::ScaraParams;

/// The default robot's file, read at compile time so that the tests and the bench follow it.
pub const ADEPT_ONE_TOML: &str = include_str!("../../../../python/peginsert/data/adept_one.toml");

/// The numbers of each `key = number` or `key = [numbers, ...]` (nested arrays flattened)
/// entry of a flat TOML table such as `adept_one.toml`; string values are skipped. Enough for
/// that file; not a TOML parser.
fn toml_numbers(text: &str) -> std::collections::HashMap<String, Vec<f64>> {
    let mut out = std::collections::HashMap::new();
    let mut entry = String::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("");
        entry.push_str(line);
        entry.push(' ');
        if entry.matches('[').count() > entry.matches(']').count() {
            continue; // an array that goes on on the next line
        }
        if let Some((key, value)) = entry.split_once('=')
            && !value.contains('"')
        {
            let numbers = value
                .split(|c: char| c == ',' || c == '[' || c == ']' || c.is_whitespace())
                .filter(|t| !t.is_empty())
                .map(|t| {
                    t.parse()
                        .unwrap_or_else(|_| panic!("adept_one.toml: {key}: {t} is not a number"))
                })
                .collect();
            out.insert(key.trim().to_owned(), numbers);
        }
        entry.clear();
    }
    out
}

/// The parameters of the default robot, `python/peginsert/data/adept_one.toml` (illustrative
/// dynamics).
pub fn adept_params() -> ScaraParams {
    let v = toml_numbers(ADEPT_ONE_TOML);
    let get = |key: &str| -> &[f64] {
        v.get(key)
            .unwrap_or_else(|| panic!("adept_one.toml has no {key}"))
    };
    let arr3 = |key: &str| -> [f64; 3] { get(key).try_into().expect("three numbers") };
    let one = |key: &str| -> f64 { get(key)[0] };
    let lim = get("joint_limits");
    ScaraParams {
        link_lengths: get("link_lengths").try_into().expect("two numbers"),
        masses: arr3("masses"),
        com_distances: get("com_distances").try_into().expect("two numbers"),
        inertias: arr3("inertias"),
        servo_stiffness: arr3("servo_stiffness"),
        servo_damping: arr3("servo_damping"),
        servo_integral: arr3("servo_integral"),
        coulomb_friction: arr3("coulomb_friction"),
        viscous_friction: arr3("viscous_friction"),
        friction_velocity: one("friction_velocity"),
        joint_limits: [[lim[0], lim[1]], [lim[2], lim[3]], [lim[4], lim[5]]],
        quill_mass: one("quill_mass"),
        quill_stiffness: one("quill_stiffness"),
        quill_damping: one("quill_damping"),
        quill_full_speed: one("quill_full_speed"),
        quill_acceleration: one("quill_acceleration"),
    }
}
