use std::collections::HashMap;

use crate::error::SfvError;

/// The most players an exact table can have: `2^M` scores of 8 bytes must be
/// addressable (`2^(M+3) <= isize::MAX`), so 59 on 64-bit targets. Memory is
/// checked separately when a table is allocated.
pub const MAX_EXACT_PLAYERS: usize = usize::BITS as usize - 5;

/// Rejects duplicate names and more players than `max` allows.
pub(crate) fn validate_players(
    names: &[String],
    max: usize,
    what: &'static str,
) -> Result<(), SfvError> {
    if names.len() > max {
        return Err(SfvError::TooManyPlayers {
            players: names.len(),
            max,
            what,
        });
    }
    let mut seen: HashMap<&str, usize> = HashMap::with_capacity(names.len());
    for (second, name) in names.iter().enumerate() {
        if let Some(&first) = seen.get(name.as_str()) {
            return Err(SfvError::DuplicatePlayer {
                name: name.clone(),
                first,
                second,
            });
        }
        seen.insert(name, second);
    }
    Ok(())
}

/// Checks `player < players`.
pub(crate) fn check_player(player: usize, players: usize) -> Result<(), SfvError> {
    if player < players {
        Ok(())
    } else {
        Err(SfvError::PlayerOutOfRange { player, players })
    }
}
