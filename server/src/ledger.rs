//! The daemon's accounts of meshes and memory. Everything that takes memory
//! for long reserves it here first, under one lock, so a check and the use
//! it admits cannot be separated by another call: a resident state and its
//! stage caches, an upload being buffered and parsed, a stage's working
//! memory. The daemon's own footprint at start is booked once, so the limit
//! bounds the process, not only the meshes; and a request is admitted
//! against the larger of the books and the process's real resident memory,
//! so an estimate that fell short makes the daemon refuse work, not exceed
//! its limit.

use std::sync::{Arc, Mutex};

use tonic::Status;

use crate::limits::Limits;

/// Meshes and bytes in use or reserved.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Usage {
    /// Resident meshes plus meshes being loaded.
    pub meshes: usize,
    /// Estimated bytes of the process: its footprint at start, resident
    /// states and every outstanding reservation.
    pub bytes: u64,
}

/// The accounts.
#[derive(Debug)]
pub struct Ledger {
    limits: Limits,
    usage: Mutex<Usage>,
    /// The process's resident bytes now.
    resident: fn() -> u64,
}

/// Meshes and bytes set aside; given back when dropped unless settled.
#[must_use = "a reservation is given back when dropped"]
#[derive(Debug)]
pub struct Reservation {
    ledger: Arc<Ledger>,
    meshes: usize,
    bytes: u64,
}

impl Ledger {
    /// Accounts under `limits`, starting with the process's footprint now
    /// as `resident` reports it.
    pub fn new(limits: Limits, resident: fn() -> u64) -> Arc<Self> {
        Arc::new(Ledger {
            limits,
            usage: Mutex::new(Usage {
                meshes: 0,
                bytes: resident(),
            }),
            resident,
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Usage> {
        self.usage.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The current usage.
    pub fn usage(&self) -> Usage {
        *self.lock()
    }

    fn admit(&self, usage: &Usage, meshes: usize, bytes: u64, what: &str) -> Result<(), Status> {
        if meshes > 0 && usage.meshes + meshes > self.limits.max_meshes {
            return Err(Status::resource_exhausted(format!(
                "{} meshes are resident or loading, the limit is {} (--max-meshes); delete one first",
                usage.meshes, self.limits.max_meshes
            )));
        }
        let now = usage.bytes.max((self.resident)());
        let after = now.saturating_add(bytes);
        if after > self.limits.max_memory_bytes {
            return Err(Status::resource_exhausted(format!(
                "{what} needs about {} MiB more; the daemon would take {} MiB, the limit is {} MiB \
                 (--max-memory-mb): delete a mesh, wait for running calls, or raise the limit",
                bytes.div_ceil(1 << 20),
                after >> 20,
                self.limits.max_memory_bytes >> 20
            )));
        }
        Ok(())
    }

    /// Reserves `meshes` mesh slots and `bytes` for `what` (named in the
    /// refusal), or refuses without reserving anything.
    pub fn reserve(
        self: &Arc<Self>,
        meshes: usize,
        bytes: u64,
        what: &str,
    ) -> Result<Reservation, Status> {
        let mut usage = self.lock();
        self.admit(&usage, meshes, bytes, what)?;
        usage.meshes += meshes;
        usage.bytes += bytes;
        Ok(Reservation {
            ledger: self.clone(),
            meshes,
            bytes,
        })
    }

    /// Gives back what a resident mesh held.
    pub fn release_resident(&self, bytes: u64) {
        let mut usage = self.lock();
        usage.meshes = usage.meshes.saturating_sub(1);
        usage.bytes = usage.bytes.saturating_sub(bytes);
    }

    /// Books a resident mesh at `new` bytes instead of `old`, unchecked:
    /// for memory already taken (a cache a failed stage left).
    pub fn rebook(&self, old: u64, new: u64) {
        let mut usage = self.lock();
        usage.bytes = usage.bytes.saturating_sub(old).saturating_add(new);
    }

    /// Replaces a resident state of `old` bytes by one of `new` bytes,
    /// giving back `work` (the stage's working memory, which held the new
    /// state while it was made), or refuses and changes nothing.
    pub fn replace(&self, old: u64, new: u64, work: &mut Reservation) -> Result<(), Status> {
        let mut usage = self.lock();
        let without = usage.bytes.saturating_sub(work.bytes).saturating_sub(old);
        let after = without.saturating_add(new);
        if after > usage.bytes && after > self.limits.max_memory_bytes {
            return Err(Status::resource_exhausted(format!(
                "the new state takes {} MiB; the daemon would take {} MiB, the limit is {} MiB \
                 (--max-memory-mb); the mesh keeps its old state",
                new.div_ceil(1 << 20),
                after >> 20,
                self.limits.max_memory_bytes >> 20
            )));
        }
        usage.bytes = after;
        work.bytes = 0;
        Ok(())
    }
}

impl Reservation {
    /// Bytes reserved.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Reserves `more` bytes on top, or refuses and keeps what it has.
    pub fn grow(&mut self, more: u64, what: &str) -> Result<(), Status> {
        let mut usage = self.ledger.lock();
        self.ledger.admit(&usage, 0, more, what)?;
        usage.bytes += more;
        self.bytes += more;
        Ok(())
    }

    /// Turns the reservation into a resident mesh of `bytes`: its mesh slot
    /// becomes the mesh's and its bytes become `bytes` (checked when more).
    pub fn settle(mut self, bytes: u64, what: &str) -> Result<(), Status> {
        let mut usage = self.ledger.lock();
        if bytes > self.bytes {
            self.ledger.admit(&usage, 0, bytes - self.bytes, what)?;
        }
        usage.bytes = usage.bytes - self.bytes + bytes;
        self.meshes = 0;
        self.bytes = 0;
        Ok(())
    }
}

impl Drop for Reservation {
    fn drop(&mut self) {
        if self.meshes == 0 && self.bytes == 0 {
            return;
        }
        let mut usage = self.ledger.lock();
        usage.meshes = usage.meshes.saturating_sub(self.meshes);
        usage.bytes = usage.bytes.saturating_sub(self.bytes);
    }
}

#[cfg(test)]
mod tests {
    use tonic::Code;

    use super::*;

    fn ledger(max_meshes: usize, max_memory: u64) -> Arc<Ledger> {
        Ledger::new(
            Limits {
                max_meshes,
                max_memory_bytes: max_memory,
                max_message_bytes: 1 << 20,
                max_upload_bytes: 1 << 20,
            },
            || 100,
        )
    }

    #[test]
    fn reservations_count_until_dropped_or_settled() {
        let l = ledger(2, 1000);
        let a = l.reserve(1, 300, "upload a").unwrap();
        let mut b = l.reserve(1, 300, "upload b").unwrap();
        assert_eq!(
            l.usage(),
            Usage {
                meshes: 2,
                bytes: 700
            }
        );
        let e = l.reserve(1, 1, "upload c").unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted);
        assert!(e.message().contains("--max-meshes"), "{e:?}");
        let e = b.grow(301, "upload b").unwrap_err();
        assert!(e.message().contains("--max-memory-mb"), "{e:?}");
        assert_eq!(l.usage().bytes, 700, "a refused growth reserves nothing");
        b.grow(300, "upload b").unwrap();
        drop(a);
        assert_eq!(
            l.usage(),
            Usage {
                meshes: 1,
                bytes: 700
            }
        );
        b.settle(50, "mesh b").unwrap();
        assert_eq!(
            l.usage(),
            Usage {
                meshes: 1,
                bytes: 150
            }
        );
        l.release_resident(50);
        assert_eq!(
            l.usage(),
            Usage {
                meshes: 0,
                bytes: 100
            }
        );
    }

    #[test]
    fn a_replaced_state_gives_back_the_stage_working_memory() {
        let l = ledger(2, 1000);
        l.reserve(1, 200, "mesh")
            .unwrap()
            .settle(200, "mesh")
            .unwrap();
        let mut work = l.reserve(0, 500, "stage").unwrap();
        assert_eq!(l.usage().bytes, 800);
        l.replace(200, 400, &mut work).unwrap();
        drop(work);
        assert_eq!(l.usage().bytes, 500);
        // Growing past the limit without a reservation covering it is refused.
        let mut none = l.reserve(0, 0, "stage").unwrap();
        assert!(l.replace(400, 1000, &mut none).is_err());
        assert_eq!(l.usage().bytes, 500);
    }

    #[test]
    fn concurrent_reservations_never_pass_the_limit_together() {
        let l = ledger(1000, 10_100);
        let granted: usize = std::thread::scope(|s| {
            let handles: Vec<_> = (0..8)
                .map(|_| {
                    let l = l.clone();
                    s.spawn(move || {
                        (0..100)
                            .filter_map(|_| l.reserve(1, 30, "x").ok())
                            .map(std::mem::forget)
                            .count()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).sum()
        });
        assert_eq!(granted, 333);
        assert!(l.usage().bytes <= 10_100);
    }

    #[test]
    fn real_memory_above_the_books_refuses_work() {
        use std::sync::atomic::{AtomicU64, Ordering};
        static RESIDENT: AtomicU64 = AtomicU64::new(0);
        let limits = Limits {
            max_meshes: 10,
            max_memory_bytes: 1000,
            max_message_bytes: 1 << 20,
            max_upload_bytes: 1 << 20,
        };
        let l = Ledger::new(limits, || RESIDENT.load(Ordering::SeqCst));
        assert_eq!(l.usage().bytes, 0);
        RESIDENT.store(950, Ordering::SeqCst);
        assert!(l.reserve(1, 50, "fits").is_ok());
        let e = l.reserve(1, 51, "too much").unwrap_err();
        assert!(e.message().contains("too much"), "{e:?}");
    }
}
