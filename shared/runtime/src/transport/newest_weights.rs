//! The newest-weights buffer both actor transports keep (the iceoryx2
//! `WeightsSubscriber` of [`super::services`] and remote's subscriber): below the
//! actor's link and the services, which both use it.

use super::WeightsView;

/// The weights an actor's subscriber keeps, on any transport: the newest valid
/// message's parameters copied into one buffer (the last one wins), whether any came
/// since they were last taken, and the invalid ones counted with the reason of the
/// last. A subscriber drains its queue into [`NewestWeights::accept`] /
/// [`NewestWeights::reject`] and answers `latest()` with [`NewestWeights::take_update`].
#[derive(Debug)]
pub struct NewestWeights<R> {
    /// [P] the newest valid weights received.
    params: Vec<f32>,
    policy_version: Option<u64>,
    updated: bool,
    rejected: u64,
    last_rejection: Option<R>,
}

impl<R> NewestWeights<R> {
    /// Holds no weights yet; `len` is the model's parameter count.
    pub fn new(len: usize) -> Self {
        Self {
            params: vec![0.0; len],
            policy_version: None,
            updated: false,
            rejected: 0,
            last_rejection: None,
        }
    }

    /// Keeps a validated message (its length is the expectation's, which validation
    /// checked).
    pub fn accept(&mut self, weights: WeightsView<'_>) {
        self.params.copy_from_slice(weights.params);
        self.policy_version = Some(weights.policy_version);
        self.updated = true;
    }

    /// Counts an invalid message; the held weights stay as they were.
    pub fn reject(&mut self, rejection: R) {
        self.rejected += 1;
        self.last_rejection = Some(rejection);
    }

    /// The newest weights if a valid message was accepted since the last call.
    pub fn take_update(&mut self) -> Option<WeightsView<'_>> {
        if !std::mem::take(&mut self.updated) {
            return None;
        }
        self.current()
    }

    /// The newest valid weights accepted so far, if any.
    pub fn current(&self) -> Option<WeightsView<'_>> {
        self.policy_version.map(|policy_version| WeightsView {
            policy_version,
            params: &self.params,
        })
    }

    /// Invalid messages counted so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Why the last invalid message was refused.
    pub fn last_rejection(&self) -> Option<&R> {
        self.last_rejection.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(policy_version: u64, params: &[f32]) -> WeightsView<'_> {
        WeightsView {
            policy_version,
            params,
        }
    }

    #[test]
    fn an_update_is_taken_once_and_the_last_accepted_wins() {
        let mut newest = NewestWeights::<String>::new(2);
        assert!(newest.take_update().is_none());
        assert!(newest.current().is_none());
        newest.accept(weights(3, &[1.0, 2.0]));
        newest.accept(weights(4, &[5.0, 6.0]));
        let taken = newest.take_update().expect("an update came");
        assert_eq!((taken.policy_version, taken.params), (4, &[5.0, 6.0][..]));
        assert!(newest.take_update().is_none(), "taken already");
        assert_eq!(newest.current().map(|w| w.policy_version), Some(4));
    }

    #[test]
    fn rejections_are_counted_and_keep_the_held_weights() {
        let mut newest = NewestWeights::new(1);
        newest.accept(weights(7, &[0.5]));
        assert!(newest.take_update().is_some());
        newest.reject("bad layout".to_string());
        newest.reject("not finite".to_string());
        assert!(newest.take_update().is_none(), "a rejection is no update");
        assert_eq!(newest.rejected(), 2);
        assert_eq!(
            newest.last_rejection().map(String::as_str),
            Some("not finite")
        );
        assert_eq!(newest.current().map(|w| w.params), Some(&[0.5][..]));
    }
}
