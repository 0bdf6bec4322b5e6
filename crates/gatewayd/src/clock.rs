use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

/// `CLOCK_MONOTONIC` in nanoseconds: the one clock of deadlines, arrivals and
/// the deadline timer, shared by every process on the host.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Wall-clock nanoseconds since the Unix epoch (MCAP log times).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// A Linux timerfd armed at absolute `CLOCK_MONOTONIC` instants.
///
/// The iceoryx2 WaitSet multiplexes with epoll, whose timeout has millisecond
/// resolution; a sample deadline needs microseconds. Attaching a timerfd as a
/// notification lets the WaitSet wake exactly at the deadline (hrtimer
/// precision) while still sleeping on the peers' events. No maintained crate
/// offers a timerfd that implements iceoryx2's `SynchronousMultiplexing`, so
/// it is written here on `libc`.
#[derive(Debug)]
pub struct DeadlineTimer {
    fd: FileDescriptor,
    armed_at: std::cell::Cell<u64>,
}

impl DeadlineTimer {
    /// A disarmed timer.
    pub fn new() -> std::io::Result<DeadlineTimer> {
        // SAFETY: plain syscall with constant flags; the result is checked.
        let raw = unsafe {
            libc::timerfd_create(
                libc::CLOCK_MONOTONIC,
                libc::TFD_NONBLOCK | libc::TFD_CLOEXEC,
            )
        };
        let fd = FileDescriptor::new(raw).ok_or_else(std::io::Error::last_os_error)?;
        Ok(DeadlineTimer {
            fd,
            armed_at: std::cell::Cell::new(0),
        })
    }

    /// Fires at `at_ns` on `CLOCK_MONOTONIC` (immediately if it has passed).
    /// Re-arming at the same instant is free.
    pub fn arm(&self, at_ns: u64) -> std::io::Result<()> {
        if at_ns == self.armed_at.get() {
            return Ok(());
        }
        let at_ns = at_ns.max(1);
        let spec = libc::itimerspec {
            it_interval: libc::timespec {
                tv_sec: 0,
                tv_nsec: 0,
            },
            it_value: libc::timespec {
                tv_sec: (at_ns / 1_000_000_000) as libc::time_t,
                tv_nsec: (at_ns % 1_000_000_000) as libc::c_long,
            },
        };
        // SAFETY: the fd is a live timerfd owned by `self`; `spec` is a valid itimerspec.
        let rc = unsafe {
            libc::timerfd_settime(
                self.fd.native_handle(),
                libc::TFD_TIMER_ABSTIME,
                &spec,
                std::ptr::null_mut(),
            )
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
        self.armed_at.set(at_ns);
        Ok(())
    }

    /// Clears the readiness after a wake-up.
    pub fn acknowledge(&self) {
        let mut expirations = 0u64;
        // SAFETY: reads at most 8 bytes into a live u64 from a non-blocking fd we own.
        unsafe {
            libc::read(
                self.fd.native_handle(),
                (&mut expirations as *mut u64).cast(),
                std::mem::size_of::<u64>(),
            )
        };
        self.armed_at.set(0);
    }
}

impl FileDescriptorBased for DeadlineTimer {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for DeadlineTimer {}
