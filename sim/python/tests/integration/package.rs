//! The package's metadata agrees with itself: one version in Cargo.toml, pyproject.toml
//! and `priornav.__version__`, and every native function the Python layer calls has
//! a stub.

use std::path::Path;

fn read(relative: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// The value of the first `key = "value"` line of `text`.
fn quoted_value(text: &str, key: &str) -> String {
    text.lines()
        .find_map(|line| {
            let rest = line
                .trim()
                .strip_prefix(key)?
                .trim_start()
                .strip_prefix('=')?;
            Some(rest.trim().trim_matches('"').to_string())
        })
        .unwrap_or_else(|| panic!("no `{key} = ...` line"))
}

#[test]
fn the_crate_the_pyproject_and_the_module_share_one_version() {
    let crate_version = env!("CARGO_PKG_VERSION");
    assert_eq!(
        quoted_value(&read("pyproject.toml"), "version"),
        crate_version
    );
    assert_eq!(
        quoted_value(&read("python/priornav/__init__.py"), "__version__"),
        crate_version
    );
}

#[test]
fn every_native_function_has_a_type_stub() {
    let lib = read("src/lib.rs");
    let stubs = read("python/priornav/_native.pyi");
    for line in lib.lines() {
        let Some(rest) = line.trim().strip_prefix("m.add_function(wrap_pyfunction!(") else {
            continue;
        };
        let name = rest.split([',', ')']).next().unwrap();
        let name = name.rsplit("::").next().unwrap();
        assert!(
            stubs.contains(&format!("def {name}(")),
            "_native.pyi has no stub for {name}"
        );
    }
    for class in ["class Env:", "class VecEnv:", "class ResetNeeded("] {
        assert!(stubs.contains(class), "_native.pyi has no `{class}`");
    }
}
