//! The process's real memory, next to the estimates: what the system says
//! it holds resident, and handing memory freed by a load or a stage back to
//! the system. The allocator otherwise keeps freed pages for reuse, so the
//! resident figure would stay at the highest transient ever reached and
//! admission, which trusts the larger of books and reality, would refuse
//! work the books have room for.

/// The resident memory of this process now, where the system says (else 0).
pub fn resident_bytes() -> u64 {
    #[cfg(target_os = "linux")]
    {
        // statm: sizes in pages; the second field is the resident set.
        let pages = std::fs::read_to_string("/proc/self/statm")
            .ok()
            .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok());
        // SAFETY: sysconf has no preconditions.
        let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
        if let (Some(p), Ok(size)) = (pages, u64::try_from(page)) {
            return p * size;
        }
    }
    0
}

/// Returns freed memory to the system, where the allocator can.
pub fn give_back_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases free memory; it locks each arena
    // itself and is safe to call from any thread at any time.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn the_resident_figure_follows_what_is_touched() {
        let before = resident_bytes();
        assert!(before > 0);
        let block = vec![1u8; 64 << 20];
        let during = resident_bytes();
        assert!(during >= before + (32 << 20), "{before} -> {during}");
        drop(block);
        give_back_freed_memory();
        assert!(resident_bytes() < during);
    }
}
