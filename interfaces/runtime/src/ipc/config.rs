//! Which iceoryx2 config a Fluxpin process uses, node creation, and dead-node cleanup.
//!
//! iceoryx2 0.10 looks for `config/iceoryx2.toml` (relative to the current
//! directory), then `$XDG_CONFIG_HOME/iceoryx2/iceoryx2.toml`, then
//! `/etc/iceoryx2/iceoryx2.toml`, and logs "No config file was loaded" when
//! none exists. We never rely on that search: [`load_config`] picks the file
//! itself and every node gets it through `NodeBuilder::config`, so the
//! global lookup never runs.

use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState};
use iceoryx2::prelude::{CallbackProgression, FileName, FilePath, NodeName, SemanticString};
use iceoryx2::service::Service;

use super::IpcError;

/// Environment variable naming the iceoryx2 config file; overrides the search.
pub const CONFIG_ENV: &str = "FLUXPIN_ICEORYX2_CONFIG";

/// Where the shipped config lives, relative to the workspace root.
pub const DEPLOY_CONFIG_RELATIVE: &str = "deploy/iceoryx2.toml";

/// Keys that iceoryx2 0.10 accepts but that `Config::default()` leaves unset
/// (`Option::None` is not written by the TOML serializer).
const OPTIONAL_KEYS: [&str; 5] = [
    "global.service.flatbuffer-schema-path",
    "defaults.event.deadline",
    "defaults.event.notifier-created-event",
    "defaults.event.notifier-dropped-event",
    "defaults.event.notifier-dead-event",
];

/// Where a config came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigSource {
    /// The file named by [`CONFIG_ENV`].
    Env(PathBuf),
    /// `deploy/iceoryx2.toml`, found above the current directory, above the executable, or in this source tree.
    Deploy(PathBuf),
    /// No file was found: `Config::default()`.
    Defaults,
}

impl std::fmt::Display for ConfigSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigSource::Env(p) => write!(f, "{} (from {CONFIG_ENV})", p.display()),
            ConfigSource::Deploy(p) => write!(f, "{}", p.display()),
            ConfigSource::Defaults => f.write_str("built-in iceoryx2 defaults"),
        }
    }
}

/// Finds the config file: [`CONFIG_ENV`] if set (it must exist), else the
/// first `deploy/iceoryx2.toml` above the current directory, above the
/// executable, or in the source tree this crate was built from.
pub fn find_config_file() -> Result<ConfigSource, IpcError> {
    if let Some(p) = std::env::var_os(CONFIG_ENV).filter(|p| !p.is_empty()) {
        let path = PathBuf::from(p);
        if !path.is_file() {
            return Err(IpcError::ConfigFile {
                path,
                reason: format!("named by {CONFIG_ENV} but is not a readable file"),
            });
        }
        return Ok(ConfigSource::Env(path));
    }
    let mut starts: Vec<PathBuf> = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        starts.push(cwd);
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        starts.push(dir);
    }
    for start in &starts {
        for dir in start.ancestors() {
            let candidate = dir.join(DEPLOY_CONFIG_RELATIVE);
            if candidate.is_file() {
                return Ok(ConfigSource::Deploy(candidate));
            }
        }
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(DEPLOY_CONFIG_RELATIVE);
    if built.is_file() {
        return Ok(ConfigSource::Deploy(built));
    }
    Ok(ConfigSource::Defaults)
}

/// Loads the config [`find_config_file`] picks, or `Config::default()` when there is none.
///
/// When a file is used it is also installed as iceoryx2's global config (first
/// call wins), so that no iceoryx2 code path falls back to its own search.
pub fn load_config() -> Result<(Config, ConfigSource), IpcError> {
    let source = find_config_file()?;
    let config = match &source {
        ConfigSource::Env(p) | ConfigSource::Deploy(p) => {
            let config = load_config_file(p)?;
            install_global(p);
            config
        }
        ConfigSource::Defaults => Config::default(),
    };
    Ok((config, source))
}

fn install_global(path: &Path) {
    let Some(s) = path.to_str() else { return };
    if let Ok(fp) = FilePath::new(s.as_bytes()) {
        // Ignored on failure: every node gets its config explicitly anyway.
        let _ = Config::setup_global_config_from_file(&fp);
    }
}

/// Reads and parses an iceoryx2 config file strictly: a TOML error or a key
/// that iceoryx2 0.10 does not know (iceoryx2 itself would silently ignore it)
/// is refused, naming the file and the key.
pub fn load_config_file(path: &Path) -> Result<Config, IpcError> {
    let text = std::fs::read_to_string(path).map_err(|e| IpcError::ConfigFile {
        path: path.to_owned(),
        reason: format!("cannot read: {e}"),
    })?;
    parse_config(&text).map_err(|reason| IpcError::ConfigFile {
        path: path.to_owned(),
        reason,
    })
}

/// Parses iceoryx2 config TOML strictly (see [`load_config_file`]); the error is the reason.
pub fn parse_config(text: &str) -> Result<Config, String> {
    let table: toml::Table = toml::from_str(text).map_err(|e| format!("invalid TOML: {e}"))?;
    let reference = toml::Table::try_from(Config::default())
        .map_err(|e| format!("cannot serialize the iceoryx2 defaults: {e}"))?;
    let mut unknown = Vec::new();
    unknown_keys(&table, &reference, "", &mut unknown);
    if !unknown.is_empty() {
        return Err(format!(
            "unknown key{} {} (not an iceoryx2 0.10 setting)",
            if unknown.len() == 1 { "" } else { "s" },
            unknown.join(", ")
        ));
    }
    toml::from_str::<Config>(text).map_err(|e| format!("invalid iceoryx2 setting: {e}"))
}

fn unknown_keys(file: &toml::Table, reference: &toml::Table, at: &str, out: &mut Vec<String>) {
    for (key, value) in file {
        let full = if at.is_empty() {
            key.clone()
        } else {
            format!("{at}.{key}")
        };
        match (value, reference.get(key)) {
            (toml::Value::Table(sub), Some(toml::Value::Table(sub_ref))) => {
                unknown_keys(sub, sub_ref, &full, out)
            }
            (_, Some(_)) => {}
            (_, None) => {
                if !OPTIONAL_KEYS.contains(&full.as_str()) {
                    out.push(full);
                }
            }
        }
    }
}

/// The default config text: `Config::default()` of iceoryx2 0.10 as TOML.
pub fn default_config_toml() -> Result<String, IpcError> {
    toml::to_string_pretty(&Config::default()).map_err(|e| IpcError::ConfigValue {
        key: "(all)",
        value: String::new(),
        reason: format!("cannot serialize the iceoryx2 defaults: {e}"),
    })
}

/// `base` with `global.prefix` set to `prefix`: every file iceoryx2 creates
/// starts with it, so two configs with different prefixes never see each
/// other's nodes or services (handy for tests).
pub fn with_prefix(base: &Config, prefix: &str) -> Result<Config, IpcError> {
    let mut config = base.clone();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| IpcError::ConfigValue {
        key: "global.prefix",
        value: prefix.to_owned(),
        reason: format!("not a valid file name ({e:?})"),
    })?;
    Ok(config)
}

/// How long [`cleanup_dead_nodes`] waits for another cleaner of the same dead
/// node. iceoryx2 serialises cleanups process-wide (one static flag), so a
/// non-blocking `try_remove_stale_resources` fails whenever another thread
/// (e.g. a node being created, which cleans up too) is cleaning at that moment.
pub const CLEANUP_TIMEOUT: std::time::Duration = std::time::Duration::from_millis(500);

/// `base` with `global.root-path` set to `root` (an absolute directory that
/// iceoryx2 creates if needed): node and service files go there instead of
/// the config's own root (`deploy/iceoryx2.toml`: `/dev/shm/iceoryx2/`). Shared
/// memory itself stays in `/dev/shm`, kept apart by the prefix, so prefer
/// [`with_prefix`] for isolation.
pub fn with_root_path(base: &Config, root: &Path) -> Result<Config, IpcError> {
    let refuse = |reason: String| IpcError::ConfigValue {
        key: "global.root-path",
        value: root.display().to_string(),
        reason,
    };
    let text = root
        .to_str()
        .ok_or_else(|| refuse("not valid UTF-8".into()))?;
    let mut dir = text.to_owned();
    if !dir.ends_with('/') {
        dir.push('/');
    }
    let path = iceoryx2::prelude::Path::new(dir.as_bytes())
        .map_err(|e| refuse(format!("not a valid iceoryx2 path ({e:?})")))?;
    let mut config = base.clone();
    config.global.set_root_path(&path);
    Ok(config)
}

/// What [`cleanup_dead_nodes`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose resources were reclaimed.
    pub cleaned: u64,
    /// Dead nodes that could not be reclaimed (no permission, or another process is cleaning them).
    pub failed: u64,
    /// Nodes found alive.
    pub alive: u64,
}

/// Reclaims, through iceoryx2, the resources of every dead node under
/// `config` (a killed process leaves its node, ports and shared memory
/// behind; `Node::list` finds it as `NodeState::Dead` and
/// `DeadNodeView::try_remove_stale_resources` removes it and unregisters its
/// ports from every service, which frees e.g. the single publisher slot).
/// Never deletes files by hand. A node another cleaner is working on is
/// waited for up to [`CLEANUP_TIMEOUT`].
pub fn cleanup_dead_nodes<S: Service>(config: &Config) -> Result<CleanupReport, IpcError> {
    let mut report = CleanupReport::default();
    Node::<S>::list(config, |state| {
        match state {
            NodeState::Dead(view) => match view.blocking_remove_stale_resources(CLEANUP_TIMEOUT) {
                Ok(()) => report.cleaned += 1,
                Err(e) => {
                    report.failed += 1;
                    tracing::debug!("iceoryx2 dead-node cleanup skipped a node: {e}");
                }
            },
            NodeState::Alive(_) => report.alive += 1,
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Cleanup {
        reason: e.to_string(),
    })?;
    if report.cleaned > 0 || report.failed > 0 {
        tracing::info!(
            cleaned = report.cleaned,
            failed = report.failed,
            "reclaimed resources of dead iceoryx2 nodes"
        );
    }
    Ok(report)
}

/// Creates an iceoryx2 node named `name` with the config [`load_config`]
/// picks, after reclaiming the resources of dead nodes.
pub fn node(name: &str) -> Result<Node<super::IpcService>, IpcError> {
    let (config, source) = load_config()?;
    tracing::debug!(node = name, config = %source, "creating iceoryx2 node");
    node_with_config(name, &config)
}

/// Creates a node named `name` for any iceoryx2 service type with an explicit
/// config, then runs [`cleanup_dead_nodes`].
pub fn node_with_config<S: Service>(name: &str, config: &Config) -> Result<Node<S>, IpcError> {
    let node_name = NodeName::new(name).map_err(|e| IpcError::Node {
        name: name.to_owned(),
        reason: format!("invalid node name ({e:?})"),
    })?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .create::<S>()
        .map_err(|e| IpcError::Node {
            name: name.to_owned(),
            reason: e.to_string(),
        })?;
    cleanup_dead_nodes::<S>(node.config())?;
    Ok(node)
}
