use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

/// A Linux eventfd: another thread's way to wake the forwarding loop's
/// iceoryx2 WaitSet, as a peer's iceoryx2 notifier does.
///
/// Samples from the other site arrive on a Zenoh thread, outside iceoryx2;
/// the WaitSet multiplexes file descriptors, and an eventfd is the one that
/// costs a single write to signal. No maintained crate offers one that
/// implements iceoryx2's `SynchronousMultiplexing`, so it is written here on
/// `libc`, beside the deadline timer.
#[derive(Debug)]
pub struct Wakeup {
    fd: FileDescriptor,
}

impl Wakeup {
    /// A fresh, unsignalled eventfd.
    pub fn new() -> std::io::Result<Wakeup> {
        // SAFETY: plain syscall with constant flags; the result is checked.
        let raw = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        let fd = FileDescriptor::new(raw).ok_or_else(std::io::Error::last_os_error)?;
        Ok(Wakeup { fd })
    }

    /// Makes the descriptor readable (wakes a waiting WaitSet). Callable
    /// from any thread; never blocks (a full counter is already signalled).
    pub fn notify(&self) {
        let one = 1u64;
        // SAFETY: writes 8 bytes from a live u64 to a non-blocking eventfd we own.
        unsafe {
            libc::write(
                self.fd.native_handle(),
                (&one as *const u64).cast(),
                std::mem::size_of::<u64>(),
            )
        };
    }

    /// Clears the readiness after a wake-up.
    pub fn acknowledge(&self) {
        let mut count = 0u64;
        // SAFETY: reads at most 8 bytes into a live u64 from a non-blocking fd we own.
        unsafe {
            libc::read(
                self.fd.native_handle(),
                (&mut count as *mut u64).cast(),
                std::mem::size_of::<u64>(),
            )
        };
    }
}

impl FileDescriptorBased for Wakeup {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for Wakeup {}
