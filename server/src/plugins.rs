//! The registry of implementations: built-ins plus plugins loaded at run
//! time. Unloading only unregisters; each stage holds its library, so a
//! stage still running keeps the code mapped until it returns.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, RwLock};

use polycube_api::pb;
use polycube_pipeline::{Origin, Registry, Stage, StageError, StageInfo, StageKind};
use tonic::Status;

use crate::status::stage_status;

/// Implementations by stage, and which plugin file registered which.
pub struct Plugins {
    registry: RwLock<Registry>,
    loaded: Mutex<BTreeMap<PathBuf, Vec<(StageKind, String)>>>,
}

impl Plugins {
    /// Starts from `registry` (the built-ins).
    pub fn new(registry: Registry) -> Self {
        Plugins {
            registry: RwLock::new(registry),
            loaded: Mutex::new(BTreeMap::new()),
        }
    }

    fn registry(&self) -> std::sync::RwLockReadGuard<'_, Registry> {
        self.registry.read().unwrap_or_else(|p| p.into_inner())
    }

    /// The implementation `name` of `kind` (empty: the default). Unknown
    /// names are NOT_FOUND; a stage with no implementation is UNIMPLEMENTED.
    pub fn get(&self, kind: StageKind, name: &str) -> Result<Arc<dyn Stage>, Status> {
        self.registry().get(kind, name).map_err(|e| match e {
            StageError::Precondition(m) => Status::not_found(m),
            other => stage_status(other),
        })
    }

    /// Implementations of `kind` (all when `None`), and the stages without any.
    pub fn list(&self, kind: Option<StageKind>) -> pb::ListImplementationsResponse {
        let registry = self.registry();
        let implementations: Vec<pb::Implementation> = registry
            .list()
            .into_iter()
            .filter(|i| kind.is_none_or(|k| k == i.kind))
            .map(|i| implementation(&registry, &i))
            .collect();
        let unimplemented = StageKind::ALL
            .into_iter()
            .filter(|k| kind.is_none_or(|kk| kk == *k) && registry.default_name(*k).is_none())
            .map(|k| polycube_convert::kind_to_proto(k) as i32)
            .collect();
        pb::ListImplementationsResponse {
            implementations,
            unimplemented,
        }
    }

    /// Loads the plugin at `path` and registers all its implementations, or
    /// none of them when one clashes with an existing name.
    pub fn load(&self, path: &Path) -> Result<Vec<pb::Implementation>, Status> {
        let key = std::fs::canonicalize(path)
            .map_err(|e| Status::not_found(format!("plugin {}: {e}", path.display())))?;
        if self
            .loaded
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .contains_key(&key)
        {
            return Err(Status::already_exists(format!(
                "plugin {} is already loaded",
                key.display()
            )));
        }
        let stages = polycube_plugin_abi::load_plugin(&key)
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        let mut registry = self.registry.write().unwrap_or_else(|p| p.into_inner());
        let mut registered: Vec<(StageKind, String)> = Vec::new();
        for stage in stages {
            // A plugin's improve_hex gets the `hex` section of its mesh from the host.
            let stage = polycube_engine::hosted(stage);
            let info = stage.info();
            if let Err(e) = registry.register(stage) {
                for (k, n) in &registered {
                    registry.unregister(*k, n.as_str());
                }
                return Err(Status::already_exists(format!(
                    "plugin {}: {e}",
                    key.display()
                )));
            }
            registered.push((info.kind, info.name));
        }
        let out = registered
            .iter()
            .filter_map(|(k, n)| registry.get(*k, n).ok())
            .map(|s| implementation(&registry, &s.info()))
            .collect();
        self.loaded
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(key, registered);
        Ok(out)
    }

    /// Unregisters the implementations the plugin at `path` registered.
    pub fn unload(&self, path: &Path) -> Result<Vec<pb::Implementation>, Status> {
        let key = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        let names = self
            .loaded
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .remove(&key)
            .ok_or_else(|| Status::not_found(format!("no plugin loaded from {}", key.display())))?;
        let mut registry = self.registry.write().unwrap_or_else(|p| p.into_inner());
        let mut removed = Vec::new();
        for (k, n) in names {
            if let Some(stage) = registry.unregister(k, &n) {
                let mut p = implementation(&registry, &stage.info());
                p.is_default = false;
                removed.push(p);
            }
        }
        Ok(removed)
    }
}

fn implementation(registry: &Registry, info: &StageInfo) -> pb::Implementation {
    let (builtin, path) = match &info.origin {
        Origin::Builtin => (true, String::new()),
        Origin::Plugin(p) => (false, p.clone()),
    };
    pb::Implementation {
        stage: polycube_convert::kind_to_proto(info.kind) as i32,
        name: info.name.clone(),
        version: info.version.clone(),
        builtin,
        path,
        is_default: registry.default_name(info.kind) == Some(info.name.as_str()),
    }
}
