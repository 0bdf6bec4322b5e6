//! Giving the forwarding loop a core: CPU affinity, `SCHED_FIFO` and locked
//! memory (`[gateway]` `forwarding-cpus`, `worker-cpus`,
//! `realtime-priority`, `lock-memory`, `predictor-thread`).
//!
//! A thread inherits the affinity of the thread that creates it. So the
//! worker set is applied to the starting thread *before* the predictors are
//! built, and every thread created during the start (the predictor threads,
//! the GP's refit thread, the recorder's writer, the metrics server)
//! inherits it; the forwarding loop then moves its own thread to the
//! forwarding set, and the threads it creates later (a reload, dropping old
//! predictors) move themselves back to the worker set. Priority and locked memory need privileges the service
//! may not have (`CAP_SYS_NICE`, `RLIMIT_MEMLOCK`): refused, they are a
//! warning and the gateway runs on without them.
//!
//! Written on `libc` directly: the calls are four, and the crates that wrap
//! them (core_affinity, thread-priority) each cover only part of them.

/// The settings, validated by the config.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RealtimeConfig {
    /// CPUs of the forwarding loop's thread; empty: unchanged.
    pub forwarding_cpus: Vec<usize>,
    /// CPUs of every other thread of the gateway; empty: unchanged.
    pub worker_cpus: Vec<usize>,
    /// `SCHED_FIFO` priority (1..=99) of the forwarding thread; `None`: the
    /// default scheduler.
    pub fifo_priority: Option<u8>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` and a pre-faulted stack, so the
    /// loop never waits on a page fault.
    pub lock_memory: bool,
    /// Each direction's predictor on a thread of its own
    /// ([`tactile_predictor::ThreadedPredictor`], in the worker set): no
    /// network run on the forwarding thread, a miss costs a copy.
    pub predictor_thread: bool,
}

/// CPUs the kernel knows of (online or not), at most `CPU_SETSIZE`: the
/// indices an affinity set can name.
pub(crate) fn configured_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
    (n.max(1) as usize).min(libc::CPU_SETSIZE as usize)
}

/// Pins the calling thread to `cpus` (nothing when empty).
pub(crate) fn pin_current_thread(cpus: &[usize], what: &str) {
    if cpus.is_empty() {
        return;
    }
    // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET write inside it, and
    // the indices were checked against CPU_SETSIZE by the config.
    let result = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        for &cpu in cpus {
            libc::CPU_SET(cpu, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if result != 0 {
        tracing::warn!(
            "cannot pin the {what} to CPUs {cpus:?}: {}; it runs where the scheduler puts it",
            std::io::Error::last_os_error()
        );
    }
}

/// Applies the forwarding thread's settings to the calling thread.
pub(crate) fn enter_forwarding_thread(config: &RealtimeConfig) {
    pin_current_thread(&config.forwarding_cpus, "forwarding thread");
    if config.lock_memory {
        // SAFETY: mlockall has no memory-safety preconditions.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            tracing::warn!(
                "cannot lock the gateway's memory (gateway.lock-memory): {}; raise RLIMIT_MEMLOCK \
                 (LimitMEMLOCK=infinity in the unit)",
                std::io::Error::last_os_error()
            );
        } else {
            prefault_stack();
        }
    }
    if let Some(priority) = config.fifo_priority {
        let param = libc::sched_param {
            sched_priority: i32::from(priority),
        };
        // SAFETY: pthread_self is always valid; param outlives the call.
        let result =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if result != 0 {
            tracing::warn!(
                "cannot run the forwarding thread at SCHED_FIFO priority {priority} \
                 (gateway.realtime-priority): {}; it runs on the default scheduler \
                 (grant CAP_SYS_NICE or LimitRTPRIO)",
                std::io::Error::from_raw_os_error(result)
            );
        }
    }
}

/// Touches the stack the loop will use, so that, with the memory locked, its
/// pages are resident before the first sample.
#[inline(never)]
fn prefault_stack() {
    let mut stack = [0u8; 256 * 1024];
    for page in stack.chunks_mut(4096) {
        page[0] = 1;
    }
    std::hint::black_box(&mut stack);
}
