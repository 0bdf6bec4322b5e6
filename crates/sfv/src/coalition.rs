use std::fmt;

use crate::error::SfvError;

/// The most players a [`Coalition`] can hold (its bitmask is a `u64`).
pub const MAX_PLAYERS: usize = u64::BITS as usize;

/// A set of players as a bitmask: bit `i` set means player `i` is present.
///
/// The bitmask is also the coalition's index in a score table, so
/// `Coalition::from_bits(5)` is `{0, 2}` and is scored at `scores[5]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Coalition(u64);

impl Coalition {
    /// The empty coalition.
    pub const EMPTY: Self = Self(0);

    /// The coalition whose bitmask is `bits`.
    pub const fn from_bits(bits: u64) -> Self {
        Self(bits)
    }

    /// The coalition of all `players` players (the grand coalition N).
    pub fn full(players: usize) -> Result<Self, SfvError> {
        match players {
            MAX_PLAYERS => Ok(Self(u64::MAX)),
            p if p < MAX_PLAYERS => Ok(Self((1u64 << p) - 1)),
            p => Err(SfvError::TooManyPlayers {
                players: p,
                max: MAX_PLAYERS,
                what: "a coalition bitmask",
            }),
        }
    }

    /// The coalition of the listed players (repeats are harmless).
    pub fn from_players(players: &[usize]) -> Result<Self, SfvError> {
        players.iter().try_fold(Self::EMPTY, |acc, &p| {
            if p < MAX_PLAYERS {
                Ok(Self(acc.0 | (1u64 << p)))
            } else {
                Err(SfvError::PlayerOutOfRange {
                    player: p,
                    players: MAX_PLAYERS,
                })
            }
        })
    }

    /// The bitmask.
    pub const fn bits(self) -> u64 {
        self.0
    }

    /// Whether player `player` is a member (false for indices beyond the bitmask).
    pub const fn contains(self, player: usize) -> bool {
        player < MAX_PLAYERS && (self.0 >> player) & 1 == 1
    }

    /// The number of members, |S|.
    pub const fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether the coalition has no members.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The members' indices in increasing order.
    pub fn members(self) -> Members {
        Members(self.0)
    }
}

impl From<u64> for Coalition {
    fn from(bits: u64) -> Self {
        Self(bits)
    }
}

impl From<Coalition> for u64 {
    fn from(c: Coalition) -> Self {
        c.0
    }
}

impl fmt::Display for Coalition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Iterator over the members of a [`Coalition`], in increasing index order.
#[derive(Debug, Clone)]
pub struct Members(u64);

impl Iterator for Members {
    type Item = usize;

    fn next(&mut self) -> Option<usize> {
        if self.0 == 0 {
            return None;
        }
        let i = self.0.trailing_zeros() as usize;
        self.0 &= self.0 - 1;
        Some(i)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.0.count_ones() as usize;
        (n, Some(n))
    }
}

impl ExactSizeIterator for Members {}

/// The names of the members of `coalition`, in player order.
pub(crate) fn member_names(coalition: Coalition, names: &[String]) -> Vec<String> {
    coalition
        .members()
        .filter_map(|i| names.get(i).cloned())
        .collect()
}
