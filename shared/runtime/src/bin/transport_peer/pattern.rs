//! Deterministic trajectory contents shared by the `transport_peer` helper and the
//! transport tests: message `k` is filled from `k` alone, so a receiver in another
//! process can check every value it got.

use runtime::transport::{
    EpisodeSummary, TrajectoryLayout, TrajectoryRegionsMut, TrajectoryView, encode_index,
};

/// Layout hash both sides agree on (any fixed value: the test owns both ends).
pub const PATTERN_LAYOUT_HASH: u64 = 0x5eed_0f7a_11ca_fe00;
/// |A| with the stop action.
pub const PATTERN_NUM_ACTIONS: u32 = 5;

/// The default message shape: T = 20, E = 16, V = 4 frames × 16 rays × 17 = 1088, C = 29.
pub fn default_layout() -> TrajectoryLayout {
    TrajectoryLayout::new(20, 16, 1088, 29).expect("the default layout is within bounds")
}

fn mix(index: usize, message: u64) -> u64 {
    index as u64 * 31 + message * 7
}

/// Visual value at flat `index` of message `message`.
pub fn visual(index: usize, message: u64) -> f32 {
    (mix(index, message) % 1000) as f32 / 1000.0
}
/// Detector score.
pub fn score(index: usize, message: u64) -> f32 {
    (mix(index, message) % 100) as f32 / 100.0
}
/// Target category (< 53).
pub fn target(index: usize, message: u64) -> u32 {
    (mix(index, message) % 53) as u32
}
/// Action (< 5).
pub fn action(index: usize, message: u64) -> u32 {
    (mix(index, message) % PATTERN_NUM_ACTIONS as u64) as u32
}
/// Reward.
pub fn reward(index: usize, message: u64) -> f32 {
    if mix(index, message).is_multiple_of(13) {
        10.0
    } else {
        -0.01
    }
}
/// Episode end flag.
pub fn done(index: usize, message: u64) -> bool {
    mix(index, message).is_multiple_of(7)
}
/// Behaviour log-probability (≤ 0).
pub fn log_prob(index: usize, message: u64) -> f32 {
    -((mix(index, message) % 11) as f32) * 0.1
}
/// Episode summaries of message `message` (0 to 2 of them).
pub fn episodes(message: u64) -> Vec<EpisodeSummary> {
    (0..message % 3)
        .map(|k| EpisodeSummary {
            success: (k % 2) as u32,
            actions: 10 + k as u32,
            shortest: 4,
            target: ((message + k) % 53) as u32,
            scene_index: (message % 20) as u32,
        })
        .collect()
}

/// Writes message `message` into the regions of a loan.
pub fn fill(regions: TrajectoryRegionsMut<'_>, message: u64) {
    for (i, v) in regions.visual.iter_mut().enumerate() {
        *v = visual(i, message);
    }
    for (i, v) in regions.scores.iter_mut().enumerate() {
        *v = score(i, message);
    }
    for (i, v) in regions.targets.iter_mut().enumerate() {
        *v = encode_index(target(i, message));
    }
    for (i, v) in regions.actions.iter_mut().enumerate() {
        *v = encode_index(action(i, message));
    }
    for (i, v) in regions.rewards.iter_mut().enumerate() {
        *v = reward(i, message);
    }
    for (i, v) in regions.dones.iter_mut().enumerate() {
        *v = if done(i, message) { 1.0 } else { 0.0 };
    }
    for (i, v) in regions.behaviour_log_probs.iter_mut().enumerate() {
        *v = log_prob(i, message);
    }
}

/// Checks every value of a received view against message `message`; names the first
/// region that differs.
#[allow(dead_code)] // used by the tests, not by the peer binary
pub fn check(view: &TrajectoryView<'_>, message: u64) -> Result<(), String> {
    let differs = |region: &str| Err(format!("message {message}: region {region} differs"));
    if !view
        .visual()
        .iter()
        .enumerate()
        .all(|(i, &v)| v == visual(i, message))
    {
        return differs("visual");
    }
    if !view
        .scores()
        .iter()
        .enumerate()
        .all(|(i, &v)| v == score(i, message))
    {
        return differs("scores");
    }
    if !view
        .targets()
        .enumerate()
        .all(|(i, v)| v == target(i, message))
    {
        return differs("targets");
    }
    if !view
        .actions()
        .enumerate()
        .all(|(i, v)| v == action(i, message))
    {
        return differs("actions");
    }
    if !view
        .rewards()
        .iter()
        .enumerate()
        .all(|(i, &v)| v == reward(i, message))
    {
        return differs("rewards");
    }
    if !view.dones().enumerate().all(|(i, v)| v == done(i, message)) {
        return differs("dones");
    }
    if !view
        .behaviour_log_probs()
        .iter()
        .enumerate()
        .all(|(i, &v)| v == log_prob(i, message))
    {
        return differs("behaviour log-probs");
    }
    if view.episodes() != episodes(message).as_slice() {
        return differs("episodes");
    }
    Ok(())
}
