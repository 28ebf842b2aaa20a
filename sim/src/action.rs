//! The agent's action set.

use serde::{Deserialize, Serialize};

/// The agent's actions *(paper)*: with stop all five, without stop the first four.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Action {
    MoveAhead,
    MoveBack,
    RotateLeft,
    RotateRight,
    Stop,
}

impl Action {
    /// All actions in index order.
    pub const ALL: [Action; 5] = [
        Action::MoveAhead,
        Action::MoveBack,
        Action::RotateLeft,
        Action::RotateRight,
        Action::Stop,
    ];

    /// Position in [`Action::ALL`] (the policy's output index).
    pub fn index(self) -> usize {
        self as usize
    }

    /// Inverse of [`Action::index`]; `None` for `index >= 5`.
    pub fn from_index(index: usize) -> Option<Action> {
        Action::ALL.get(index).copied()
    }

    /// The action set of a setting: 5 actions with stop, the first 4 without.
    pub fn action_set(with_stop: bool) -> &'static [Action] {
        if with_stop {
            &Action::ALL
        } else {
            &Action::ALL[..4]
        }
    }
}
