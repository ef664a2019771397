//! The machine's monotonic clock (`CLOCK_MONOTONIC`), which the daemon and every controller on
//! the machine share: the base of request deadlines ([`super::types::GraspRequest::deadline_us`])
//! and of heartbeat ages ([`super::types::Health::clock_us`]). Python reads the same clock as
//! `time.monotonic_ns() // 1000` (docs/IPC.md, "Deadlines").

/// Now on the monotonic clock, in µs since an arbitrary point (the machine's boot on Linux).
pub fn now_us() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC exists on every Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64).saturating_mul(1_000_000).saturating_add(ts.tv_nsec as u64 / 1000)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_clock_moves_forward() {
        let a = super::now_us();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = super::now_us();
        assert!(a > 0 && b >= a + 2000, "{a} {b}");
    }
}
