//! torch's process-wide settings, in one place: intra-op threads and the float mode.

/// Sets torch's intra-op threads (tiny ops are slower on many threads) and
/// flush-to-zero on the calling thread.
pub fn configure_torch(threads: usize) {
    tch::set_num_threads(threads as i32);
    flush_denormals();
}

/// Sets flush-to-zero and denormals-are-zero for this thread's float unit (what
/// `torch.set_flush_denormal(True)` does; tch does not expose it). Adam's second
/// moment of a weight whose gradient is zero (a dead ReLU unit) decays by β₂ per
/// step through the subnormal range for thousands of steps, and every op that
/// touches a subnormal is many times slower: Adam's `mul` and `addcdiv` kernels were
/// 9.5 % of a training run's profile before this and under 1 % after.
pub fn flush_denormals() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: reads and writes this thread's MXCSR register only; FTZ (bit 15) and
    // DAZ (bit 6) change how subnormal floats round, nothing else.
    unsafe {
        let mut csr: u32 = 0;
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
        csr |= (1 << 15) | (1 << 6);
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack));
    }
}
