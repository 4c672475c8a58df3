//! The processes' log: `tracing` events to stderr, filtered by `RUST_LOG`.
//!
//! `RUST_LOG` is a comma-separated list of directives, each a level (`warn`) or a
//! target and its level (`fluxpin_plant_sim=debug`); unset or empty means `info`.
//! A value that does not parse is reported on stderr and `info` is used, so a typo
//! never silences a run. Span and field filters (tracing-subscriber's `EnvFilter`) are
//! not offered: no one here uses them, and their regex engine was among the longest
//! compiles of the build.

use std::io::IsTerminal;
use tracing_subscriber::filter::Targets;

/// The filter `RUST_LOG` names (see the module doc); `program` prefixes the report of a
/// value that does not parse.
fn filter_from_env(program: &str) -> Targets {
    let value = std::env::var("RUST_LOG").ok();
    filter_from(value.as_deref()).unwrap_or_else(|(v, e)| {
        eprintln!("{program}: RUST_LOG = {v:?} not understood ({e}); logging at info");
        info()
    })
}

fn info() -> Targets {
    Targets::new().with_default(tracing::Level::INFO)
}

/// The filter of a `RUST_LOG` value, or the value and why it does not parse.
fn filter_from(value: Option<&str>) -> Result<Targets, (String, String)> {
    match value {
        Some(v) if !v.trim().is_empty() => v.parse().map_err(|e| (v.to_owned(), format!("{e}"))),
        _ => Ok(info()),
    }
}

/// Installs the stderr subscriber with the `RUST_LOG` filter (the module doc) unless one
/// is installed already; `show_target` prints each event's module path. Colour only on a
/// terminal: under `sil` stderr is a log file read by people and tools.
pub fn init_stderr(program: &str, show_target: bool) {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(show_target)
        .with_ansi(std::io::stderr().is_terminal());
    let _ = tracing_subscriber::registry()
        .with(fmt)
        .with(filter_from_env(program))
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing::Level;

    #[test]
    fn levels_and_targets_parse_unset_is_info_and_a_bad_value_is_refused() {
        let t = filter_from(Some("warn,fluxpin_plant_sim=debug")).unwrap();
        assert!(t.would_enable("fluxpin_plant_sim::cycle", &Level::DEBUG));
        assert!(!t.would_enable("fluxpin_fsw_linux", &Level::INFO));
        assert!(t.would_enable("fluxpin_fsw_linux", &Level::WARN));
        for unset in [None, Some(""), Some("  ")] {
            let t = filter_from(unset).unwrap();
            assert!(t.would_enable("any", &Level::INFO), "{unset:?}");
            assert!(!t.would_enable("any", &Level::DEBUG), "{unset:?}");
        }
        let (v, why) = filter_from(Some("info,x=loud")).unwrap_err();
        assert_eq!(v, "info,x=loud");
        assert!(!why.is_empty());
    }
}
