//! The episode state machine: actions, reset, step, rewards and observations.

/// The agent's actions *(paper)*: with stop all five, without stop the first four.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Action {
    MoveAhead,
    MoveBack,
    RotateLeft,
    RotateRight,
    Stop,
}
