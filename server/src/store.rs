//! The resident meshes. Each sits behind its own async mutex, so calls on
//! different meshes run in parallel while calls on one mesh queue in arrival
//! order. A snapshot of each mesh's info is kept beside the lock so listing
//! never waits for a running stage.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};

use polycube_pipeline::{PipelineState, StageCache, StageKind, check_order};
use polycube_proto::pb;
use tonic::Status;

use crate::checkpoint::Checkpoints;
use crate::limits::{Limits, state_bytes};

/// What one mesh's lock guards.
pub struct MeshSlot {
    /// The current state.
    pub state: PipelineState,
    /// Per implementation, the data it keeps between calls on this mesh.
    pub caches: HashMap<(StageKind, String), StageCache>,
}

/// One resident mesh.
pub struct MeshEntry {
    /// Its id.
    pub id: String,
    /// The state, locked for the duration of each call that reads or runs on it.
    pub slot: Arc<tokio::sync::Mutex<MeshSlot>>,
    /// The info of the current state, for callers that must not wait.
    info: Mutex<pb::MeshInfo>,
    /// Estimated bytes of the current state.
    bytes: AtomicU64,
    /// Set once deleted, so a stage finishing afterwards writes no checkpoint.
    deleted: AtomicBool,
}

impl MeshEntry {
    /// The info snapshot.
    pub fn info(&self) -> pb::MeshInfo {
        self.info.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Whether the mesh has been deleted.
    pub fn is_deleted(&self) -> bool {
        self.deleted.load(Ordering::SeqCst)
    }
}

/// Every resident mesh, the limits and the checkpoint directory.
pub struct MeshStore {
    meshes: RwLock<BTreeMap<String, Arc<MeshEntry>>>,
    next_id: AtomicU64,
    /// The limits in force.
    pub limits: Limits,
    checkpoints: Option<Checkpoints>,
}

impl MeshStore {
    /// An empty store.
    pub fn new(limits: Limits, checkpoints: Option<Checkpoints>) -> Self {
        MeshStore {
            meshes: RwLock::new(BTreeMap::new()),
            next_id: AtomicU64::new(1),
            limits,
            checkpoints,
        }
    }

    /// Loads every checkpoint; returns how many were restored and the
    /// problems with the others.
    pub fn restore(&self) -> (usize, Vec<String>) {
        let Some(cp) = &self.checkpoints else {
            return (0, Vec::new());
        };
        let (states, problems) = cp.restore_all();
        let n = states.len();
        for (id, state) in states {
            if let Some(k) = id.rsplit('-').next().and_then(|k| k.parse::<u64>().ok()) {
                self.next_id.fetch_max(k + 1, Ordering::SeqCst);
            }
            self.insert_entry(id, state);
        }
        (n, problems)
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, BTreeMap<String, Arc<MeshEntry>>> {
        self.meshes.read().unwrap_or_else(|p| p.into_inner())
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, BTreeMap<String, Arc<MeshEntry>>> {
        self.meshes.write().unwrap_or_else(|p| p.into_inner())
    }

    /// Estimated bytes of every resident state.
    pub fn memory(&self) -> u64 {
        self.read()
            .values()
            .map(|e| e.bytes.load(Ordering::SeqCst))
            .sum()
    }

    /// Adds a freshly loaded mesh under a new id, if the limits allow, and
    /// checkpoints it.
    pub fn add(&self, state: PipelineState) -> Result<Arc<MeshEntry>, Status> {
        let bytes = state_bytes(&state);
        {
            let meshes = self.read();
            self.limits.check_mesh_count(meshes.len())?;
            let current: u64 = meshes
                .values()
                .map(|e| e.bytes.load(Ordering::SeqCst))
                .sum();
            self.limits.check_memory(current, 0, bytes)?;
        }
        let n = self.next_id.fetch_add(1, Ordering::SeqCst);
        let id = format!("{}-{n}", id_stem(&state.mesh.name));
        if let Some(cp) = &self.checkpoints {
            cp.save(&id, &state).map_err(|e| {
                Status::internal(format!("cannot write the checkpoint of {id}: {e}"))
            })?;
        }
        Ok(self.insert_entry(id, state))
    }

    fn insert_entry(&self, id: String, state: PipelineState) -> Arc<MeshEntry> {
        let entry = Arc::new(MeshEntry {
            id: id.clone(),
            info: Mutex::new(mesh_info(&id, &state)),
            bytes: AtomicU64::new(state_bytes(&state)),
            slot: Arc::new(tokio::sync::Mutex::new(MeshSlot {
                state,
                caches: HashMap::new(),
            })),
            deleted: AtomicBool::new(false),
        });
        self.write().insert(id, entry.clone());
        entry
    }

    /// The mesh `id`, or NOT_FOUND.
    pub fn get(&self, id: &str) -> Result<Arc<MeshEntry>, Status> {
        self.read().get(id).cloned().ok_or_else(|| {
            Status::not_found(format!(
                "no resident mesh {id:?}; ListMeshes shows the resident ones"
            ))
        })
    }

    /// Every resident mesh, by id.
    pub fn list(&self) -> Vec<Arc<MeshEntry>> {
        self.read().values().cloned().collect()
    }

    /// Replaces the state of `entry` (whose slot the caller holds) after a
    /// stage: checks the memory limit, checkpoints, then publishes. On any
    /// error the slot keeps its old state.
    pub fn commit(
        &self,
        entry: &MeshEntry,
        slot: &mut MeshSlot,
        next: PipelineState,
    ) -> Result<(), Status> {
        let new_bytes = state_bytes(&next);
        let old_bytes = entry.bytes.load(Ordering::SeqCst);
        self.limits
            .check_memory(self.memory(), old_bytes, new_bytes)?;
        if entry.is_deleted() {
            return Err(Status::not_found(format!(
                "mesh {} was deleted while the stage ran",
                entry.id
            )));
        }
        if let Some(cp) = &self.checkpoints {
            cp.save(&entry.id, &next).map_err(|e| {
                Status::internal(format!("cannot write the checkpoint of {}: {e}", entry.id))
            })?;
        }
        *entry.info.lock().unwrap_or_else(|p| p.into_inner()) = mesh_info(&entry.id, &next);
        entry.bytes.store(new_bytes, Ordering::SeqCst);
        slot.state = next;
        Ok(())
    }

    /// Deletes mesh `id` once its running call (if any) has finished.
    pub async fn delete(&self, id: &str) -> Result<(), Status> {
        let entry = self.get(id)?;
        let _slot = entry.slot.lock().await;
        entry.deleted.store(true, Ordering::SeqCst);
        self.write().remove(id);
        if let Some(cp) = &self.checkpoints {
            cp.remove(id).map_err(|e| {
                Status::internal(format!("cannot remove the checkpoint of {id}: {e}"))
            })?;
        }
        Ok(())
    }
}

/// A file-name-safe id stem from a mesh name: its file stem, lower case,
/// other characters replaced by `_`.
fn id_stem(name: &str) -> String {
    let stem = std::path::Path::new(name)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("mesh");
    let clean: String = stem
        .chars()
        .take(40)
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if clean.is_empty() {
        "mesh".into()
    } else {
        clean
    }
}

/// The info message of a state.
pub fn mesh_info(id: &str, state: &PipelineState) -> pb::MeshInfo {
    let mesh = &state.mesh;
    let m = mesh.mesh();
    pb::MeshInfo {
        mesh_id: id.to_string(),
        name: mesh.name.clone(),
        input_vertices: mesh.input_vertices as u64,
        input_tets: mesh.input_tets as u64,
        vertices: m.vertex_count() as u64,
        tets: m.tet_count() as u64,
        boundary_facets: m.conn().boundary.len() as u64,
        split_tets: mesh.split.split_tets as u64,
        topology: Some(polycube_proto::topology_summary(&mesh.topology)),
        warnings: mesh.warnings.clone(),
        history: state
            .history
            .iter()
            .map(|(k, n)| pb::HistoryEntry {
                stage: polycube_proto::kind_to_proto(*k) as i32,
                implementation: n.clone(),
            })
            .collect(),
        runnable: StageKind::ALL
            .into_iter()
            .filter(|k| check_order(state, *k).is_ok())
            .map(|k| polycube_proto::kind_to_proto(k) as i32)
            .collect(),
        report_json: serde_json::to_string(&state.report).unwrap_or_else(|_| "{}".into()),
        memory_bytes: state_bytes(state),
        surface_triangles: state
            .surface
            .as_ref()
            .map_or(0, |s| s.triangles.len() as u64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_stems_are_safe_file_names() {
        assert_eq!(id_stem("/data/My Cube.mesh"), "my_cube");
        assert_eq!(id_stem("../../etc/passwd"), "passwd");
        assert_eq!(id_stem(""), "mesh");
    }
}
