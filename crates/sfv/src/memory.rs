//! Allocation of a `2^M` table with the memory checked first.
//!
//! Linux overcommits: a large reservation usually succeeds and the process
//! is killed later, when the oracle fills the pages. So the size is compared
//! with `MemAvailable` first. `/proc/meminfo` is read by hand because this
//! one number does not justify a system-information dependency.

use crate::error::SfvError;
use crate::players::MAX_EXACT_PLAYERS;

/// The bytes the kernel reports as available to new allocations, where it does.
pub(crate) fn available_memory() -> Option<u64> {
    if !cfg!(target_os = "linux") {
        return None;
    }
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_mem_available(&meminfo)
}

fn parse_mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut fields = line["MemAvailable:".len()..].split_whitespace();
    let value: u64 = fields.next()?.parse().ok()?;
    match fields.next() {
        Some("kB") => value.checked_mul(1024),
        None => Some(value),
        Some(_) => None,
    }
}

/// A zeroed table of `2^players` scores, or a typed error when it cannot be
/// addressed or would not fit in memory.
pub(crate) fn allocate_table(players: usize) -> Result<Vec<f64>, SfvError> {
    if players > MAX_EXACT_PLAYERS {
        return Err(SfvError::TooManyPlayers {
            players,
            max: MAX_EXACT_PLAYERS,
            what: "an exact score table",
        });
    }
    let len = 1usize << players;
    let bytes = (len as u128) * std::mem::size_of::<f64>() as u128;
    // Below this size a failure is implausible and reading /proc/meminfo
    // would cost more than scoring a small game.
    const CHECK_ABOVE_BYTES: u128 = 64 << 20;
    let available = if bytes > CHECK_ABOVE_BYTES {
        available_memory()
    } else {
        None
    };
    if let Some(a) = available
        && bytes > u128::from(a)
    {
        return Err(SfvError::InsufficientMemory {
            players,
            bytes,
            available,
        });
    }
    let mut table = Vec::new();
    table
        .try_reserve_exact(len)
        .map_err(|_| SfvError::InsufficientMemory {
            players,
            bytes,
            available,
        })?;
    table.resize(len, 0.0);
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mem_available_is_read_in_bytes() {
        let meminfo =
            "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:   18000000 kB\n";
        assert_eq!(parse_mem_available(meminfo), Some(18_000_000 * 1024));
        assert_eq!(parse_mem_available("MemTotal: 5 kB\n"), None);
        assert_eq!(parse_mem_available("MemAvailable: lots kB\n"), None);
    }

    #[test]
    fn a_table_beyond_the_address_space_is_refused_before_allocating() {
        let err = allocate_table(MAX_EXACT_PLAYERS + 1).unwrap_err();
        assert!(
            matches!(err, SfvError::TooManyPlayers { players, .. } if players == MAX_EXACT_PLAYERS + 1)
        );
    }

    #[test]
    fn a_table_larger_than_memory_is_refused() {
        // 2^45 scores are 256 TiB.
        let err = allocate_table(45).unwrap_err();
        assert!(
            matches!(err, SfvError::InsufficientMemory { players: 45, bytes, .. } if bytes == 1u128 << 48),
            "{err:?}"
        );
    }

    #[test]
    fn a_small_table_is_zeroed() {
        assert_eq!(allocate_table(3).unwrap(), vec![0.0; 8]);
    }
}
