//! Process-wide settings the suite's binaries start with.

/// Keeps freed heap memory for reuse instead of handing it back to the
/// kernel. Every attempt allocates and frees buffers of 2-24 MB (the
/// changed patches, their tensors, the CNN's activations, the 10 MB
/// observation copies); glibc serves those from fresh `mmap`s and trims
/// the heap after them, so each one pays a page fault per 4 KB page again
/// (7-8 ms for 16 MB on this project's VM). With mmap kept for blocks over
/// 32 MB (glibc's largest threshold) and trimming only past 1 GB, resident
/// memory stays at the episode's peak (a few hundred MB) and the loop's
/// decision took ~3 ms less (scoop bench loop, four runs each way).
/// `GLIBC_TUNABLES` set by the user still wins where it names these.
pub fn keep_freed_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        if std::env::var_os("GLIBC_TUNABLES")
            .is_some_and(|t| t.to_string_lossy().contains("glibc.malloc."))
        {
            return;
        }
        // SAFETY: mallopt only changes allocator parameters; called at
        // start-up, before the threads that allocate are spawned.
        let (mmap, trim) = unsafe {
            (
                libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20),
                libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30),
            )
        };
        if mmap != 1 || trim != 1 {
            log::warn!("mallopt refused the heap settings (mmap threshold {mmap}, trim {trim}); allocations stay as glibc's defaults");
        }
    }
}
