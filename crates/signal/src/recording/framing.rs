//! A check of record framing, made before the mcap crate reads a file.
//!
//! mcap 0.26's `MessageStream` sets no record length limit, so its linear
//! reader trusts every length: a record inside an uncompressed chunk that
//! claims more bytes than remain in the chunk underflows the chunk's
//! remaining count, and a length near 2^64 overflows when the 9-byte
//! opcode and length are added (panics with overflow checks; wrapped counts
//! and records read out of frame without). Found by the `recording` fuzz
//! target, the first from a one-byte change of a recording.
//!
//! File layout (MCAP spec): the 8-byte magic, then records `opcode: u8,
//! length: u64 LE, content`. A chunk (opcode 0x06) holds
//! `message_start_time: u64, message_end_time: u64, uncompressed_size: u64,
//! uncompressed_crc: u32, compression: u32-prefixed string, records:
//! u64-prefixed bytes`; with an empty `compression`, `records` is itself a
//! sequence of records.

const OPCODE_LEN: usize = 9;
const CHUNK: u8 = 0x06;

/// The file offset of the first record that overruns: a top-level record
/// running past the end of the file (cut short, or a damaged length; the
/// reader adds 9 to a length near 2^64), or an uncompressed chunk whose
/// inner records overrun it (checked as far as the file goes, as the
/// reader streams them). Framing broken in a way the mcap reader itself
/// reports passes.
pub(super) fn first_overrun(bytes: &[u8]) -> Option<usize> {
    if !bytes.starts_with(mcap::MAGIC) {
        return None;
    }
    let mut at = mcap::MAGIC.len();
    while let (Some(&opcode), Some(len)) = (bytes.get(at), u64_at(bytes, at + 1)) {
        let start = at + OPCODE_LEN;
        let end = usize::try_from(len)
            .ok()
            .and_then(|len| start.checked_add(len))
            .filter(|&end| end <= bytes.len());
        let content = &bytes[start..end.unwrap_or(bytes.len())];
        if end.is_none() || (opcode == CHUNK && uncompressed_records_overrun(content)) {
            return Some(at);
        }
        at = end?;
    }
    None
}

fn uncompressed_records_overrun(chunk: &[u8]) -> bool {
    // Three times and a CRC, then the compression name.
    let name_at = 8 + 8 + 8 + 4;
    let Some(name_len) = u32_at(chunk, name_at).and_then(|n| usize::try_from(n).ok()) else {
        return false;
    };
    let records_at = name_at + 4 + name_len;
    if name_len != 0 {
        return false;
    }
    let Some(records_len) = u64_at(chunk, records_at) else {
        return false;
    };
    let mut remaining = records_len;
    let mut at = records_at + 8;
    while remaining > 0 {
        if remaining < OPCODE_LEN as u64 {
            return true;
        }
        let Some(len) = u64_at(chunk, at + 1) else {
            return false;
        };
        match len.checked_add(OPCODE_LEN as u64) {
            Some(size) if size <= remaining => {
                remaining -= size;
                at = match usize::try_from(size).ok().and_then(|s| at.checked_add(s)) {
                    Some(next) => next,
                    None => return false,
                };
            }
            _ => return true,
        }
    }
    false
}

fn u64_at(bytes: &[u8], at: usize) -> Option<u64> {
    let b = bytes.get(at..at.checked_add(8)?)?;
    Some(u64::from_le_bytes(b.try_into().ok()?))
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(b.try_into().ok()?))
}
