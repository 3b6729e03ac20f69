//! The resident meshes. Each sits behind its own async mutex, so calls on
//! different meshes run in parallel while calls on one mesh queue in arrival
//! order. A snapshot of each mesh's info is kept beside the lock so listing
//! never waits for a running stage. Meshes and their memory are booked in
//! the [`Ledger`], which admits a mesh before it is inserted.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};

use polycube_api::pb;
use polycube_pipeline::{PipelineState, StageCache, StageKind, check_order};
use tonic::Status;

use crate::checkpoint::Checkpoints;
use crate::ledger::{Ledger, Reservation};
use crate::limits::{Limits, cache_bytes};
use crate::names;

/// What one mesh's lock guards.
pub struct MeshSlot {
    /// The current state.
    pub state: PipelineState,
    /// Per implementation, the data it keeps between calls on this mesh.
    pub caches: StageCaches,
}

/// The stage caches of one mesh, by stage and implementation. Only calls
/// holding the slot's exclusive lock touch them; the mutex is there
/// because a cache need not be `Sync` while the slot, read by exports
/// side by side, must be. Under `&mut` it is never contended.
#[derive(Default)]
pub struct StageCaches(Mutex<HashMap<(StageKind, String), StageCache>>);

impl StageCaches {
    fn map(&mut self) -> &mut HashMap<(StageKind, String), StageCache> {
        self.0.get_mut().unwrap_or_else(|p| p.into_inner())
    }

    /// Takes the cache of `key` out (none if there is none yet).
    pub fn take(&mut self, key: &(StageKind, String)) -> StageCache {
        self.map().remove(key).unwrap_or(None)
    }

    /// Puts the cache of `key` back.
    pub fn put(&mut self, key: (StageKind, String), cache: StageCache) {
        self.map().insert(key, cache);
    }

    /// Drops the caches of stages after `kind`.
    pub fn keep_through(&mut self, kind: StageKind) {
        self.map().retain(|(k, _), _| *k <= kind);
    }

    /// The stages that hold a cache.
    fn kinds(&self) -> Vec<StageKind> {
        let map = self.0.lock().unwrap_or_else(|p| p.into_inner());
        map.iter()
            .filter(|(_, cache)| cache.is_some())
            .map(|((kind, _), _)| *kind)
            .collect()
    }
}

impl MeshSlot {
    /// Estimated bytes of the state and of the caches kept for stages up
    /// to `through` (all: `None`).
    pub fn bytes_with_caches(&self, state: &PipelineState, through: Option<StageKind>) -> u64 {
        let tets = state.mesh.mesh().tet_count() as u64;
        let caches: u64 = self
            .caches
            .kinds()
            .into_iter()
            .filter(|kind| through.is_none_or(|t| *kind <= t))
            .map(|kind| cache_bytes(kind, tets))
            .sum();
        state.memory_bytes() + caches
    }
}

/// One resident mesh.
pub struct MeshEntry {
    /// Its id.
    pub id: String,
    /// The state: written under an exclusive lock by each call that runs
    /// on it, read under a shared one by exports, so a client's exports
    /// of one mesh run side by side.
    pub slot: Arc<tokio::sync::RwLock<MeshSlot>>,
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
    /// The accounts of meshes and memory.
    pub ledger: Arc<Ledger>,
    checkpoints: Option<Checkpoints>,
}

impl MeshStore {
    /// An empty store booking into `ledger`.
    pub fn new(limits: Limits, ledger: Arc<Ledger>, checkpoints: Option<Checkpoints>) -> Self {
        MeshStore {
            meshes: RwLock::new(BTreeMap::new()),
            next_id: AtomicU64::new(1),
            limits,
            ledger,
            checkpoints,
        }
    }

    /// Loads every checkpoint the limits admit; returns how many were
    /// restored and the problems with the others, which stay on disk.
    pub fn restore(&self) -> (usize, Vec<String>) {
        let Some(cp) = &self.checkpoints else {
            return (0, Vec::new());
        };
        // A checkpoint larger than all the memory allowed cannot be resident.
        let (states, mut problems) = cp.restore_all(self.limits.max_memory_bytes);
        let mut n = 0;
        for (id, state) in states {
            // Ids are never reused, not even those of checkpoints left on disk.
            if let Some(k) = id.rsplit('-').next().and_then(|k| k.parse::<u64>().ok()) {
                self.next_id.fetch_max(k + 1, Ordering::SeqCst);
            }
            if let Err(e) = names::check_mesh_name(&state.mesh.name) {
                problems.push(format!("{id}: {}", e.message()));
                continue;
            }
            let bytes = state.memory_bytes();
            let admitted = self
                .ledger
                .reserve(1, bytes, &format!("restoring mesh {id}"))
                .and_then(|r| r.settle(bytes, "the restored mesh"));
            match admitted {
                Ok(()) => {
                    self.insert_entry(id, state, bytes);
                    n += 1;
                }
                Err(e) => problems.push(format!("{id}: left on disk: {}", e.message())),
            }
        }
        (n, problems)
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, BTreeMap<String, Arc<MeshEntry>>> {
        self.meshes.read().unwrap_or_else(|p| p.into_inner())
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, BTreeMap<String, Arc<MeshEntry>>> {
        self.meshes.write().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds a freshly loaded mesh under a new id, in the mesh slot
    /// `reservation` holds (its bytes become the state's), and checkpoints it.
    pub fn add(
        &self,
        state: PipelineState,
        reservation: Reservation,
    ) -> Result<Arc<MeshEntry>, Status> {
        let bytes = state.memory_bytes();
        let n = self.next_id.fetch_add(1, Ordering::SeqCst);
        let id = format!("{}-{n}", id_stem(&state.mesh.name));
        if let Some(cp) = &self.checkpoints {
            cp.save(&id, &state).map_err(|e| {
                Status::internal(format!("cannot write the checkpoint of {id}: {e}"))
            })?;
        }
        if let Err(e) = reservation.settle(bytes, "the prepared mesh") {
            if let Some(cp) = &self.checkpoints {
                let _ = cp.remove(&id);
            }
            return Err(e);
        }
        Ok(self.insert_entry(id, state, bytes))
    }

    fn insert_entry(&self, id: String, state: PipelineState, bytes: u64) -> Arc<MeshEntry> {
        let entry = Arc::new(MeshEntry {
            id: id.clone(),
            info: Mutex::new(mesh_info(&id, &state)),
            bytes: AtomicU64::new(bytes),
            slot: Arc::new(tokio::sync::RwLock::new(MeshSlot {
                state,
                caches: StageCaches::default(),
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
                "no resident mesh {}; ListMeshes shows the resident ones",
                names::shown(id)
            ))
        })
    }

    /// Every resident mesh, by id.
    pub fn list(&self) -> Vec<Arc<MeshEntry>> {
        self.read().values().cloned().collect()
    }

    /// Books the mesh of `slot` afresh after its caches changed without a
    /// new state (a stage that failed after building one).
    pub fn rebook(&self, entry: &MeshEntry, slot: &MeshSlot) {
        let new = slot.bytes_with_caches(&slot.state, None);
        let old = entry.bytes.swap(new, Ordering::SeqCst);
        self.ledger.rebook(old, new);
    }

    /// Replaces the state of `entry` (whose slot the caller holds) after a
    /// stage of `kind` whose working memory `work` reserved: books the new
    /// state with the caches that stay, checkpoints, then publishes. On any
    /// error the slot keeps its old state and the books their old figures.
    pub fn commit(
        &self,
        entry: &MeshEntry,
        slot: &mut MeshSlot,
        kind: StageKind,
        next: PipelineState,
        work: &mut Reservation,
    ) -> Result<(), Status> {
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
        // Later stages' caches go with the state they were built for.
        let new_bytes = slot.bytes_with_caches(&next, Some(kind));
        let old_bytes = entry.bytes.load(Ordering::SeqCst);
        if let Err(e) = self.ledger.replace(old_bytes, new_bytes, work) {
            // The checkpoint on disk must be the state that stays.
            if let Some(cp) = &self.checkpoints {
                let _ = cp.save(&entry.id, &slot.state);
            }
            return Err(e);
        }
        *entry.info.lock().unwrap_or_else(|p| p.into_inner()) = mesh_info(&entry.id, &next);
        entry.bytes.store(new_bytes, Ordering::SeqCst);
        slot.state = next;
        Ok(())
    }

    /// Deletes mesh `id` once its running call (if any) has finished. The
    /// checkpoint goes first, durably: a crash at any point afterwards
    /// cannot bring the mesh back, and a checkpoint that cannot be removed
    /// leaves the mesh resident, so memory and disk agree.
    pub async fn delete(&self, id: &str) -> Result<(), Status> {
        let entry = self.get(id)?;
        let _slot = entry.slot.write().await;
        if entry.is_deleted() {
            return Err(Status::not_found(format!(
                "mesh {} was deleted by another call",
                names::shown(id)
            )));
        }
        if let Some(cp) = &self.checkpoints {
            cp.remove(id).map_err(|e| {
                Status::internal(format!(
                    "cannot remove the checkpoint of {id}: {e}; the mesh stays resident"
                ))
            })?;
        }
        entry.deleted.store(true, Ordering::SeqCst);
        self.write().remove(id);
        self.ledger
            .release_resident(entry.bytes.load(Ordering::SeqCst));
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
        topology: Some(polycube_convert::topology_summary(&mesh.topology)),
        warnings: mesh.warnings.clone(),
        history: state
            .history
            .iter()
            .map(|(k, n)| pb::HistoryEntry {
                stage: polycube_convert::kind_to_proto(*k) as i32,
                implementation: n.clone(),
            })
            .collect(),
        runnable: StageKind::ALL
            .into_iter()
            .filter(|k| check_order(state, *k).is_ok())
            .map(|k| polycube_convert::kind_to_proto(k) as i32)
            .collect(),
        report_json: serde_json::to_string(&state.report).unwrap_or_else(|_| "{}".into()),
        memory_bytes: state.memory_bytes(),
        surface_triangles: state
            .surface
            .as_ref()
            .map_or(0, |s| s.triangles.len() as u64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn store_with_checkpoints(dir: &std::path::Path) -> MeshStore {
        let limits = Limits {
            max_meshes: 4,
            max_memory_bytes: 1 << 30,
            max_message_bytes: 1 << 20,
            max_upload_bytes: 1 << 30,
        };
        let (cp, _) = Checkpoints::open(dir).unwrap();
        MeshStore::new(limits, Ledger::new(limits, || 0), Some(cp))
    }

    fn bent_tube() -> PipelineState {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/bent_tube.mesh");
        let raw = polycube_mesh::io::read_path(&path).unwrap();
        PipelineState::new(Arc::new(
            polycube_mesh::PreparedMesh::prepare(&raw).unwrap(),
        ))
    }

    #[tokio::test]
    async fn a_checkpoint_that_cannot_be_removed_leaves_the_mesh_resident() {
        let dir = std::env::temp_dir().join(format!("polycubed-store-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = store_with_checkpoints(&dir);
        let slot = store.ledger.reserve(1, 0, "test").unwrap();
        let entry = store.add(bent_tube(), slot).unwrap();
        let usage = store.ledger.usage();
        // A directory where the checkpoint file was: unlink fails, even for root.
        let file = dir.join(format!("{}.state.pb", entry.id));
        std::fs::remove_file(&file).unwrap();
        std::fs::create_dir(&file).unwrap();
        std::fs::write(file.join("x"), "").unwrap();
        let e = store.delete(&entry.id).await.unwrap_err();
        assert!(e.message().contains("stays resident"), "{e:?}");
        assert!(store.get(&entry.id).is_ok());
        assert_eq!(store.ledger.usage(), usage);
        std::fs::remove_dir_all(&file).unwrap();
        store.delete(&entry.id).await.unwrap();
        assert!(store.get(&entry.id).is_err());
        assert_eq!(store.ledger.usage().meshes, 0);
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert!(left.is_empty(), "{left:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[tokio::test]
    async fn exports_of_one_mesh_share_it_and_a_stage_waits_for_them() {
        let limits = Limits {
            max_meshes: 4,
            max_memory_bytes: 1 << 30,
            max_message_bytes: 1 << 20,
            max_upload_bytes: 1 << 30,
        };
        let store = MeshStore::new(limits, Ledger::new(limits, || 0), None);
        let reservation = store.ledger.reserve(1, 0, "test").unwrap();
        let entry = store.add(bent_tube(), reservation).unwrap();
        let first = entry.slot.clone().read_owned().await;
        let second = tokio::time::timeout(
            std::time::Duration::from_secs(10),
            entry.slot.clone().read_owned(),
        )
        .await
        .expect("a second export does not wait for the first");
        assert!(entry.slot.try_write().is_err(), "a stage waits for exports");
        drop(first);
        assert!(
            entry.slot.try_write().is_err(),
            "a stage waits for every export"
        );
        drop(second);
        assert!(entry.slot.try_write().is_ok());
    }

    #[test]
    fn stage_caches_are_taken_put_back_and_dropped_after_a_stage() {
        let mut caches = StageCaches::default();
        let key = |kind| (kind, "builtin".to_string());
        caches.put(key(StageKind::Rounding), Some(Box::new(1u8)));
        caches.put(key(StageKind::Quantize), Some(Box::new(2u8)));
        caches.put(key(StageKind::Repair), None);
        let mut kinds = caches.kinds();
        kinds.sort();
        assert_eq!(kinds, [StageKind::Rounding, StageKind::Quantize]);
        caches.keep_through(StageKind::HardAlign);
        assert_eq!(caches.kinds(), [StageKind::Rounding]);
        let taken = caches.take(&key(StageKind::Rounding));
        assert_eq!(
            taken.and_then(|c| c.downcast::<u8>().ok()).map(|b| *b),
            Some(1)
        );
        assert!(caches.take(&key(StageKind::Rounding)).is_none());
        assert!(caches.kinds().is_empty());
    }

    #[test]
    fn id_stems_are_safe_file_names() {
        assert_eq!(id_stem("/data/My Cube.mesh"), "my_cube");
        assert_eq!(id_stem("../../etc/passwd"), "passwd");
        assert_eq!(id_stem(""), "mesh");
    }
}
