//! Diagnostic output, the same in every process: `RUST_LOG` (tracing-subscriber's
//! `EnvFilter` syntax: `debug`, `zenoh=debug,remote=trace`, ...) turns on the
//! dependencies' and priornav's own `tracing` events (and the `log` records of crates
//! such as rustls), written to stderr. Without `RUST_LOG` nothing is written: a
//! process's output is its progress lines alone.
//!
//! Whatever `RUST_LOG` says, the latest warnings and errors are kept in memory (a few,
//! bounded), so an error message can name a reason that a dependency logged but did
//! not return: a Zenoh session that cannot connect returns only "Unable to connect to
//! any of [..]" and logs why (refused, unreachable, TLS) as a warning
//! ([`ProblemMark`]).
//!
//! iceoryx2 has a logger of its own (on stderr, errors only by default). `RUST_LOG`
//! sets its level too: the level `RUST_LOG` gives the target `iceoryx2` (`debug`
//! or `iceoryx2=info`; never quieter than errors unless it says `off`), unless
//! iceoryx2's own `IOX2_LOG_LEVEL` is set, which wins.

use std::collections::VecDeque;
use std::io::IsTerminal;
use std::sync::{Mutex, OnceLock};

use tracing::Level;
use tracing::field::{Field, Visit};
use tracing_subscriber::filter::{EnvFilter, LevelFilter, Targets};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{Layer, fmt};

/// The variable that turns the diagnostics on.
pub const FILTER_VARIABLE: &str = "RUST_LOG";

/// Warnings and errors kept for error messages (the newest ones).
const KEPT_PROBLEMS: usize = 64;
/// Longest text kept of one warning or error.
const PROBLEM_TEXT_LIMIT: usize = 600;

/// Installs this process's diagnostics (see the module doc): `RUST_LOG`'s events on
/// stderr, the record of recent warnings and errors, and iceoryx2's log level. Call
/// it first thing in `main`; later calls do nothing. A `RUST_LOG` that does not parse
/// is reported on stderr and ignored (diagnostics stay off), never fatal.
pub fn install() {
    static INSTALLED: OnceLock<()> = OnceLock::new();
    INSTALLED.get_or_init(|| {
        let requested = std::env::var(FILTER_VARIABLE)
            .ok()
            .filter(|text| !text.trim().is_empty());
        let filter = match &requested {
            None => EnvFilter::new("off"),
            Some(text) => EnvFilter::builder().parse(text).unwrap_or_else(|error| {
                eprintln!(
                    "warning: {FILTER_VARIABLE}={text:?} is not a valid filter ({error}); \
                     diagnostics stay off"
                );
                EnvFilter::new("off")
            }),
        };
        let stderr = fmt::layer()
            .with_writer(std::io::stderr)
            .with_ansi(std::io::stderr().is_terminal())
            .with_filter(filter);
        let recorder = ProblemRecorder.with_filter(LevelFilter::WARN);
        // Fails only when the process already has a global subscriber (a test that
        // installed its own): that one keeps the events.
        let _ = tracing_subscriber::registry()
            .with(stderr)
            .with(recorder)
            .try_init();
        set_iceoryx2_log_level();
        tracing::debug!(filter = requested.as_deref(), "diagnostics on");
    });
}

/// Sets iceoryx2's log level from `RUST_LOG` (see the module doc); `IOX2_LOG_LEVEL`,
/// when set, wins. Errors only when `RUST_LOG` says nothing of iceoryx2. The runtime
/// calls it whenever it creates an iceoryx2 node (iceoryx2 has one global level).
pub fn set_iceoryx2_log_level() {
    use iceoryx2::prelude::LogLevel;
    let requested = std::env::var(FILTER_VARIABLE).ok();
    let level = match requested
        .as_deref()
        .and_then(|text| level_for(text, "iceoryx2"))
    {
        None => LogLevel::Error,
        Some(LevelFilter::OFF) => LogLevel::Fatal,
        Some(level) if level >= LevelFilter::TRACE => LogLevel::Trace,
        Some(level) if level >= LevelFilter::DEBUG => LogLevel::Debug,
        Some(level) if level >= LevelFilter::INFO => LogLevel::Info,
        Some(level) if level >= LevelFilter::WARN => LogLevel::Warn,
        Some(_) => LogLevel::Error,
    };
    iceoryx2::prelude::set_log_level_from_env_or(level);
}

/// The level the filter `text` (`RUST_LOG` syntax) gives events of `target`, or
/// `None` when no directive names it or a prefix of it and there is no bare level.
/// Directives with span or field parts are not about a whole target and are skipped.
fn level_for(text: &str, target: &str) -> Option<LevelFilter> {
    let targets = text
        .split(',')
        .map(str::trim)
        .filter(|directive| !directive.is_empty() && !directive.contains(['[', '{']))
        .filter_map(|directive| directive.parse::<Targets>().ok())
        .fold(Targets::new(), |all, one| {
            let all = match one.default_level() {
                Some(level) => all.with_default(level),
                None => all,
            };
            all.with_targets(one.iter())
        });
    let named = targets.iter().any(|(name, _)| target.starts_with(name));
    if !named && targets.default_level().is_none() {
        return None;
    }
    let enabled = [
        Level::TRACE,
        Level::DEBUG,
        Level::INFO,
        Level::WARN,
        Level::ERROR,
    ]
    .into_iter()
    .find(|level| targets.would_enable(target, level));
    Some(enabled.map_or(LevelFilter::OFF, LevelFilter::from_level))
}

/// One warning or error as recorded.
struct Problem {
    sequence: u64,
    target: String,
    text: String,
}

/// The newest [`KEPT_PROBLEMS`] warnings and errors and the count of all so far.
struct RecentProblems {
    kept: VecDeque<Problem>,
    recorded: u64,
}

fn recent() -> &'static Mutex<RecentProblems> {
    static RECENT: OnceLock<Mutex<RecentProblems>> = OnceLock::new();
    RECENT.get_or_init(|| {
        Mutex::new(RecentProblems {
            kept: VecDeque::with_capacity(KEPT_PROBLEMS),
            recorded: 0,
        })
    })
}

/// A place in the stream of recorded warnings and errors: take one before a call
/// whose failure a dependency explains only in its log, and ask it afterwards what
/// was logged since.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProblemMark(u64);

impl ProblemMark {
    /// The mark after everything recorded so far.
    pub fn now() -> ProblemMark {
        let recent = recent()
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        ProblemMark(recent.recorded)
    }

    /// The warnings and errors recorded since this mark whose target starts with
    /// `target_prefix` (`"zenoh"`), oldest first, each distinct text once. Empty when
    /// none were, or when [`install`] was not called in this process.
    pub fn problems_since(self, target_prefix: &str) -> Vec<String> {
        let recent = recent()
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let mut texts: Vec<String> = Vec::new();
        for problem in &recent.kept {
            if problem.sequence >= self.0
                && problem.target.starts_with(target_prefix)
                && !texts.contains(&problem.text)
            {
                texts.push(problem.text.clone());
            }
        }
        texts
    }
}

/// The layer that keeps warnings and errors for [`ProblemMark::problems_since`].
struct ProblemRecorder;

impl<S: tracing::Subscriber> Layer<S> for ProblemRecorder {
    fn on_event(&self, event: &tracing::Event<'_>, _context: Context<'_, S>) {
        let mut text = EventText::default();
        event.record(&mut text);
        let mut line = text.message;
        if !text.fields.is_empty() {
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(&text.fields.join(" "));
        }
        if line.len() > PROBLEM_TEXT_LIMIT {
            let mut end = PROBLEM_TEXT_LIMIT;
            while !line.is_char_boundary(end) {
                end -= 1;
            }
            line.truncate(end);
            line.push_str("...");
        }
        let mut recent = recent()
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let sequence = recent.recorded;
        recent.recorded += 1;
        if recent.kept.len() == KEPT_PROBLEMS {
            recent.kept.pop_front();
        }
        recent.kept.push_back(Problem {
            sequence,
            target: event.metadata().target().to_string(),
            text: line.trim().to_string(),
        });
    }
}

/// An event's message and its other fields as `name=value`.
#[derive(Default)]
struct EventText {
    message: String,
    fields: Vec<String>,
}

impl Visit for EventText {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message = value.to_string();
        } else {
            self.fields.push(format!("{}={value}", field.name()));
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.message = format!("{value:?}");
        } else if !field.name().starts_with("log.") {
            // (`log.target`, `log.file`, ...: where a `log` record came from.)
            self.fields.push(format!("{}={value:?}", field.name()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_level_of_a_target_follows_the_most_specific_directive() {
        assert_eq!(level_for("debug", "iceoryx2"), Some(LevelFilter::DEBUG));
        assert_eq!(
            level_for("warn,iceoryx2=trace", "iceoryx2"),
            Some(LevelFilter::TRACE)
        );
        assert_eq!(
            level_for("debug,iceoryx2=off", "iceoryx2"),
            Some(LevelFilter::OFF)
        );
        // Directives about other targets say nothing of iceoryx2.
        assert_eq!(level_for("zenoh=debug", "iceoryx2"), None);
        assert_eq!(
            level_for("zenoh=debug,info", "iceoryx2"),
            Some(LevelFilter::INFO)
        );
        // Span and field directives are skipped, not misread.
        assert_eq!(level_for("[serve]=debug", "iceoryx2"), None);
        assert_eq!(level_for("", "iceoryx2"), None);
    }

    #[test]
    fn warnings_are_kept_for_error_messages_from_a_mark_on() {
        install();
        tracing::warn!(target: "zenoh::test", "before the mark");
        let mark = ProblemMark::now();
        tracing::warn!(target: "zenoh::test", "Unable to connect to tcp/127.0.0.1:1! refused");
        tracing::warn!(target: "zenoh::test", "Unable to connect to tcp/127.0.0.1:1! refused");
        tracing::error!(target: "zenoh::other", code = 7, "it broke");
        tracing::warn!(target: "quinn", "not Zenoh's");
        tracing::info!(target: "zenoh::test", "not a problem");
        assert_eq!(
            mark.problems_since("zenoh"),
            vec![
                "Unable to connect to tcp/127.0.0.1:1! refused".to_string(),
                "it broke code=7".to_string(),
            ]
        );
        assert!(ProblemMark::now().problems_since("zenoh").is_empty());
    }
}
