//! Where a file came from: this process's command line and the build of its binary
//! (crate version, git commit and dirty flag, compiler), recorded in config.json and
//! eval.json. The build's part comes from `build.rs`.

use runtime::run_config::Provenance;

/// The provenance of this process: its command line and working directory now, its
/// binary's build.
pub fn this_process() -> Provenance {
    Provenance {
        command_line: std::env::args_os()
            .map(|arg| arg.to_string_lossy().into_owned())
            .collect(),
        working_dir: std::env::current_dir().unwrap_or_default(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        commit: env!("PRIORNAV_GIT_COMMIT").to_string(),
        dirty: match env!("PRIORNAV_GIT_DIRTY") {
            "true" => Some(true),
            "false" => Some(false),
            _ => None,
        },
        rustc: env!("PRIORNAV_RUSTC_VERSION").to_string(),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_build_is_described() {
        let provenance = super::this_process();
        assert!(provenance.rustc.starts_with("rustc "), "{provenance:?}");
        assert_eq!(provenance.version, env!("CARGO_PKG_VERSION"));
        // Built from this repository's checkout, the commit is a full hash; from a
        // tarball, unknown (and then nothing is known of its changes).
        match provenance.commit.as_str() {
            "unknown" => assert_eq!(provenance.dirty, None),
            commit => {
                assert_eq!(commit.len(), 40, "{commit}");
                assert!(commit.bytes().all(|b| b.is_ascii_hexdigit()), "{commit}");
                assert!(provenance.dirty.is_some());
            }
        }
        assert!(!provenance.command_line.is_empty());
    }
}
