//! The implementations available for each stage, built-in and loaded.

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::stage::{Precondition, Stage, StageError, StageInfo, StageKind};

/// Implementations by stage and name, with a default per stage.
#[derive(Clone, Default)]
pub struct Registry {
    stages: BTreeMap<(StageKind, String), Arc<dyn Stage>>,
    defaults: BTreeMap<StageKind, String>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `stage`; the first implementation of a kind becomes its default.
    /// Refuses a second implementation with the same kind and name.
    pub fn register(&mut self, stage: Arc<dyn Stage>) -> Result<(), StageError> {
        let info = stage.info();
        let key = (info.kind, info.name.clone());
        if self.stages.contains_key(&key) {
            return Err(StageError::precondition(format!(
                "an implementation {:?} of stage {} is already registered",
                info.name,
                info.kind.name()
            )));
        }
        self.defaults.entry(info.kind).or_insert(info.name);
        self.stages.insert(key, stage);
        Ok(())
    }

    /// Removes an implementation; the default falls back to the first remaining one.
    pub fn unregister(&mut self, kind: StageKind, name: &str) -> Option<Arc<dyn Stage>> {
        let removed = self.stages.remove(&(kind, name.to_string()));
        if self.defaults.get(&kind).map(String::as_str) == Some(name) {
            self.defaults.remove(&kind);
            if let Some(((_, first), _)) = self
                .stages
                .range((kind, String::new())..)
                .find(|((k, _), _)| *k == kind)
            {
                self.defaults.insert(kind, first.clone());
            }
        }
        removed
    }

    /// The implementation `name` of `kind`, or its default when `name` is empty.
    pub fn get(&self, kind: StageKind, name: &str) -> Result<Arc<dyn Stage>, StageError> {
        let name = if name.is_empty() {
            self.defaults.get(&kind).ok_or_else(|| {
                StageError::Unimplemented(format!(
                    "no implementation of stage {} is available",
                    kind.name()
                ))
            })?
        } else {
            name
        };
        self.stages
            .get(&(kind, name.to_string()))
            .cloned()
            .ok_or_else(|| {
                StageError::Precondition(Precondition::NotFound {
                    stage: kind.name(),
                    name: name.to_string(),
                    available: self
                        .stages
                        .keys()
                        .filter(|(k, _)| *k == kind)
                        .map(|(_, n)| n.clone())
                        .collect(),
                })
            })
    }

    /// Every implementation, by stage then name.
    pub fn list(&self) -> Vec<StageInfo> {
        self.stages.values().map(|s| s.info()).collect()
    }

    /// The default implementation name of `kind`.
    pub fn default_name(&self, kind: StageKind) -> Option<&str> {
        self.defaults.get(&kind).map(String::as_str)
    }
}
