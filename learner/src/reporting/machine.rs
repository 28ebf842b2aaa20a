//! RESULTS.md's "Machine" section: the machine `reproduce.sh` describes in
//! `machine.txt` (cpu, cores, memory, os, trainer), and the builds that trained and
//! evaluated the runs, generated from each run's recorded provenance (config.json's
//! `provenance`, eval.json's) rather than written by hand. Runs recorded before
//! provenance existed keep machine.txt's hand-written `commit:` and `rustc:` lines,
//! labelled as such.

use runtime::run_config::{Provenance, RunProvenance};
use std::collections::BTreeMap;
use std::fmt::Write;

/// What one run recorded of where it came from.
#[derive(Clone, Copy, Debug)]
pub struct RunBuilds<'a> {
    pub name: &'a str,
    /// config.json's: the trainer that created the run, and each that resumed it.
    pub trained: Option<&'a RunProvenance>,
    /// eval.json's: the evaluation of the selected checkpoint.
    pub evaluated: Option<&'a Provenance>,
}

/// machine.txt's keys the builds replace once every run records its own.
const BUILD_KEYS: [&str; 2] = ["commit:", "rustc:"];

/// The section's Markdown list (empty when there is nothing to say).
pub fn machine_section(machine_txt: &str, runs: &[RunBuilds]) -> String {
    let recorded = runs.iter().filter(|r| r.trained.is_some()).count();
    let by_hand = runs.len() - recorded;
    let mut out = String::new();
    for line in machine_txt.lines().filter(|l| !l.trim().is_empty()) {
        let build_line = BUILD_KEYS.iter().any(|key| line.starts_with(key));
        if build_line && recorded > 0 && by_hand == 0 {
            continue;
        }
        if build_line && recorded > 0 {
            let _ = writeln!(
                out,
                "- {line} (by hand, for the {by_hand} run(s) recorded before provenance)"
            );
        } else {
            let _ = writeln!(out, "- {line}");
        }
    }
    if recorded > 0 {
        let trained = group(runs.iter().flat_map(|r| {
            r.trained
                .into_iter()
                .flat_map(|p| std::iter::once(&p.created_by).chain(&p.resumed_by))
                .map(|p| (build_name(p), r.name))
        }));
        let evaluated = group(
            runs.iter()
                .filter_map(|r| r.evaluated.map(|p| (build_name(p), r.name))),
        );
        for (what, builds) in [("trained by", trained), ("evaluated by", evaluated)] {
            for (build, names) in builds {
                let _ = writeln!(out, "- {what} {build}: {}", names.join(", "));
            }
        }
    }
    out
}

/// `commit 1a2b3c4d5e6f (dirty), rustc 1.95.0 (59807616e 2026-04-14)`.
fn build_name(provenance: &Provenance) -> String {
    let commit = match provenance.commit.as_str() {
        "unknown" => "an unknown commit (not built in a git checkout)".to_string(),
        commit => format!("commit {}", &commit[..commit.len().min(12)]),
    };
    let dirty = match provenance.dirty {
        Some(true) => " with uncommitted changes",
        _ => "",
    };
    let rustc = provenance
        .rustc
        .strip_prefix("rustc ")
        .unwrap_or(&provenance.rustc);
    format!(
        "{commit}{dirty} (priornav {}, rustc {rustc})",
        provenance.version
    )
}

/// Run names by build, each name once per build, in the order first seen.
fn group<'a>(pairs: impl Iterator<Item = (String, &'a str)>) -> BTreeMap<String, Vec<&'a str>> {
    let mut builds: BTreeMap<String, Vec<&str>> = BTreeMap::new();
    for (build, name) in pairs {
        let names = builds.entry(build).or_default();
        if !names.contains(&name) {
            names.push(name);
        }
    }
    builds
}

#[cfg(test)]
mod tests {
    use super::*;

    fn provenance(commit: &str, dirty: Option<bool>) -> Provenance {
        Provenance {
            command_line: vec!["learner".into(), "train".into()],
            working_dir: "/work".into(),
            version: "0.1.0".into(),
            commit: commit.into(),
            dirty,
            rustc: "rustc 1.95.0 (59807616e 2026-04-14)".into(),
        }
    }

    const MACHINE: &str = "cpu: AMD EPYC\ncores: 2\nrustc: rustc 1.90\ncommit: abc (by hand)\n";

    #[test]
    fn builds_come_from_the_runs_and_replace_the_hand_written_lines() {
        let a = "a".repeat(40);
        let b = "b".repeat(40);
        let first = RunProvenance {
            created_by: provenance(&a, Some(false)),
            resumed_by: vec![provenance(&b, Some(true))],
        };
        let second = RunProvenance {
            created_by: provenance(&a, Some(false)),
            resumed_by: Vec::new(),
        };
        let evaluation = provenance(&b, Some(true));
        let runs = [
            RunBuilds {
                name: "kitchen-gcn-s1",
                trained: Some(&first),
                evaluated: Some(&evaluation),
            },
            RunBuilds {
                name: "kitchen-gcn-s2",
                trained: Some(&second),
                evaluated: None,
            },
        ];
        let section = machine_section(MACHINE, &runs);
        assert!(
            section.starts_with("- cpu: AMD EPYC\n- cores: 2\n"),
            "{section}"
        );
        assert!(!section.contains("by hand"), "{section}");
        assert!(
            section.contains(
                "- trained by commit aaaaaaaaaaaa (priornav 0.1.0, rustc 1.95.0 (59807616e \
                 2026-04-14)): kitchen-gcn-s1, kitchen-gcn-s2\n"
            ),
            "{section}"
        );
        assert!(
            section.contains("- trained by commit bbbbbbbbbbbb with uncommitted changes"),
            "{section}"
        );
        assert!(
            section.contains("with uncommitted changes (priornav 0.1.0, rustc 1.95.0 (59807616e 2026-04-14)): kitchen-gcn-s1\n- evaluated by"),
            "{section}"
        );

        // A run from before provenance: the hand-written lines stay, labelled.
        let old = RunBuilds {
            name: "bathroom-a3c-s1",
            trained: None,
            evaluated: None,
        };
        let section = machine_section(MACHINE, &[runs[0], old]);
        assert!(
            section.contains(
                "- commit: abc (by hand) (by hand, for the 1 run(s) recorded before provenance)"
            ),
            "{section}"
        );
        // Only such runs: machine.txt as it is.
        assert_eq!(
            machine_section(MACHINE, &[old]),
            "- cpu: AMD EPYC\n- cores: 2\n- rustc: rustc 1.90\n- commit: abc (by hand)\n"
        );
    }
}
