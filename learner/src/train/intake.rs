//! The learner's intake: what turns received messages into update batches (the
//! batcher, in Sample Factory's terms), apart from the update and the event loop
//! (`serve.rs`).
//!
//! ```text
//!   links ──receive (only when nothing is pending)──> pending round
//!   pending ──validate──> bad: counted by reason, dropped
//!           ──valid────> slot `filled` of the batch (or added to the gradient sum)
//!   messages_per_update slots filled ──> a ready update; the rest of the round stays
//!                                         pending for the next one
//! ```
//!
//! A round takes turns between the actors (`LearnerLink::receive`); its messages stay
//! borrowed (a local one is a shared-memory sample) until worked off, also across an
//! update: the next cycle works off what is pending before it receives again.

use crate::train::common::EPISODE_WINDOW;
use anyhow::Result;
use learning::loss::LossStats;
use learning::model::ModelDims;
use learning::trajectory::TrajectoryBatch;
use runtime::transport::learner_link::{
    DropCounts, DropReason, LearnerLink, ReceivedMessage, Round, SequenceGaps,
};
use runtime::transport::{
    Expectation, GradientExpectation, GradientView, LOSS_TERMS, copy_message_into_batch,
    loss_from_terms,
};
use sim::metrics::EpisodeWindow;
use std::time::Instant;

/// An actor-gradients run's next update, gathered from the gradient messages: the
/// sum of their gradients and loss terms, each weighted by its environments (divided
/// by all of them when the update is made: the loss averages over environments, so
/// that is the gradient of all the rollouts at once), their frames, and the policy
/// version each environment acted with.
pub struct GradientSum {
    pub gradient: Vec<f32>,
    /// The loss terms in the message's order ([`runtime::transport::loss_terms`]).
    loss_terms: [f64; LOSS_TERMS],
    envs: usize,
    pub frames: u64,
    pub policy_versions: Vec<u64>,
}

impl GradientSum {
    fn new(num_params: usize) -> GradientSum {
        GradientSum {
            gradient: vec![0.0; num_params],
            loss_terms: [0.0; LOSS_TERMS],
            envs: 0,
            frames: 0,
            policy_versions: Vec::new(),
        }
    }

    fn add(&mut self, view: &GradientView<'_>) {
        let envs = view.envs();
        let weight = envs as f32;
        for (sum, g) in self.gradient.iter_mut().zip(view.gradient()) {
            *sum += weight * g;
        }
        for (sum, term) in self.loss_terms.iter_mut().zip(view.loss_terms()) {
            *sum += envs as f64 * term;
        }
        self.envs += envs;
        self.frames += view.frames();
        self.policy_versions
            .extend(std::iter::repeat_n(view.policy_version(), envs));
    }

    /// Turns the weighted sums into weighted means (once every message is in) and
    /// returns the update's loss.
    pub fn finish(&mut self) -> LossStats {
        let envs = self.envs.max(1);
        let share = 1.0 / envs as f32;
        for g in &mut self.gradient {
            *g *= share;
        }
        loss_from_terms(self.loss_terms.map(|term| term / envs as f64))
    }

    pub fn clear(&mut self) {
        self.gradient.fill(0.0);
        self.loss_terms = [0.0; LOSS_TERMS];
        self.envs = 0;
        self.frames = 0;
        self.policy_versions.clear();
    }
}

/// What the learner takes from its actors: trajectories, copied into the update's
/// batch, or (an actor-gradients run) the gradients of them, summed.
enum Incoming {
    /// The update batch: `messages_per_update` slots of E columns.
    Trajectories(TrajectoryBatch),
    /// What every gradient message is checked against, and the update's sum so far.
    Gradients(GradientExpectation, GradientSum),
}

/// A complete update's input, borrowed from the intake until the update is made.
pub enum ReadyUpdate<'a> {
    /// `messages_per_update` trajectories in one batch.
    Trajectories(&'a TrajectoryBatch),
    /// `messages_per_update` gradients summed (call [`GradientSum::finish`], then
    /// [`GradientSum::clear`] once applied).
    Gradients(&'a mut GradientSum),
}

/// Validated messages copied into the next update's batch (or summed into its
/// gradient), the round still pending, and the episode window and the drop and gap
/// counters the messages feed.
pub struct Intake {
    incoming: Incoming,
    /// Slots of the batch filled so far.
    filled: usize,
    messages_per_update: usize,
    /// Received and not yet worked off; kept across updates.
    pending: Round,
    pub window: EpisodeWindow,
    pub dropped: DropCounts,
    pub gaps: SequenceGaps,
    /// When the last message was taken (for the "waiting for trajectories" notice).
    pub last_message: Instant,
}

impl Intake {
    /// An intake for updates of `messages_per_update` messages of `envs` environments
    /// x `rollout` steps; `gradients` for an actor-gradients run.
    pub fn new(
        (rollout, envs): (usize, usize),
        dims: &ModelDims,
        messages_per_update: usize,
        gradients: Option<GradientExpectation>,
    ) -> Intake {
        let incoming = match gradients {
            Some(expectation) => {
                Incoming::Gradients(expectation, GradientSum::new(expectation.num_params))
            }
            None => Incoming::Trajectories(TrajectoryBatch::zeros(
                rollout,
                messages_per_update * envs,
                dims,
            )),
        };
        Intake {
            incoming,
            filled: 0,
            messages_per_update,
            pending: Round::new(),
            window: EpisodeWindow::new(EPISODE_WINDOW),
            dropped: DropCounts::default(),
            gaps: SequenceGaps::default(),
            last_message: Instant::now(),
        }
    }

    /// Messages per update.
    pub fn messages_per_update(&self) -> usize {
        self.messages_per_update
    }

    /// Receives a round from every link unless messages are still pending (at most
    /// what one update needs from a link with flow control: the rest waits
    /// unacknowledged, so remote actors keep few messages in flight and their policy
    /// lag stays low). True when messages are pending after it.
    pub fn receive(&mut self, links: &mut [Box<dyn LearnerLink>]) -> Result<bool> {
        if self.pending.is_empty() {
            for link in links {
                link.receive(
                    self.messages_per_update,
                    &mut self.pending,
                    &mut self.dropped,
                )?;
            }
        }
        Ok(!self.pending.is_empty())
    }

    /// Works off pending messages until an update is complete and returns it; `None`
    /// when the pending messages ran out first (the slots filled so far stay filled).
    pub fn next_update(&mut self, expectation: &Expectation) -> Option<ReadyUpdate<'_>> {
        while let Some(received) = self.pending.pop_front() {
            if self.take(received, expectation) {
                return Some(match &mut self.incoming {
                    Incoming::Trajectories(batch) => ReadyUpdate::Trajectories(batch),
                    Incoming::Gradients(_, sum) => ReadyUpdate::Gradients(sum),
                });
            }
        }
        None
    }

    /// Counts a whole update's messages as dropped because the update refused them.
    pub fn count_rejected_update(&mut self) {
        for _ in 0..self.messages_per_update {
            self.dropped.count(DropReason::UpdateRejected);
        }
    }

    /// Validates one received message (local or remote: the same validation) and
    /// copies it into the next free slot (or counts why it was dropped); a local sample
    /// is released at once. True when the batch is full (and the next message starts a
    /// new one).
    fn take(&mut self, received: Box<dyn ReceivedMessage>, expectation: &Expectation) -> bool {
        let copied = match &mut self.incoming {
            Incoming::Trajectories(batch) => match received.view(expectation) {
                Ok(view) => {
                    self.gaps.observe(view.actor_id(), view.sequence());
                    for summary in view.episodes() {
                        self.window.push(summary.record());
                    }
                    copy_message_into_batch(&view, self.filled, batch)
                        .map_err(|_| DropReason::Shape)
                }
                Err(error) => Err(DropReason::of(&error)),
            },
            Incoming::Gradients(expectation, sum) => match received.gradient_view(expectation) {
                Ok(view) => {
                    self.gaps.observe(view.actor_id(), view.sequence());
                    for summary in view.episodes() {
                        self.window.push(summary.record());
                    }
                    sum.add(&view);
                    Ok(())
                }
                Err(error) => Err(DropReason::of(&error)),
            },
        };
        drop(received);
        match copied {
            Ok(()) => {
                self.filled += 1;
                self.last_message = Instant::now();
            }
            Err(reason) => self.dropped.count(reason),
        }
        if self.filled == self.messages_per_update {
            self.filled = 0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::transport::learner_link::LinkActors;
    use runtime::transport::{
        MessageError, TrajectoryHeader, TrajectoryLayout, TrajectoryView, ValueDomain,
        encode_index, validate,
    };
    use std::cell::RefCell;
    use std::rc::Rc;
    use std::time::Duration;

    const LAYOUT_HASH: u64 = 0x77;

    fn dims() -> ModelDims {
        ModelDims {
            visual_len: 4,
            scores_len: 1,
            word_dim: 3,
            num_nodes: 2,
            num_actions: 5,
        }
    }

    fn expectation() -> Expectation {
        let dims = dims();
        Expectation {
            layout_hash: LAYOUT_HASH,
            layout: TrajectoryLayout::new(3, 2, dims.visual_len, dims.detections_len()).unwrap(),
            num_actions: dims.num_actions as u32,
            domain: ValueDomain::navigation(dims.num_actions),
        }
    }

    /// A trajectory in memory whose visual input is `tag` everywhere (so the batch
    /// shows which message filled which slot), from actor 0 with `sequence`.
    struct Message {
        header: TrajectoryHeader,
        payload: Vec<f32>,
    }

    impl Message {
        fn new(tag: f32, sequence: u64) -> Message {
            let layout = expectation().layout;
            let mut header =
                TrajectoryHeader::new(&layout, LAYOUT_HASH, 0, expectation().num_actions);
            header.sequence = sequence;
            let mut payload = vec![0.0; layout.total_len()];
            let regions = layout.split_mut(&mut payload).unwrap();
            regions.visual.fill(tag);
            regions.targets.fill(encode_index(1));
            regions.actions.fill(encode_index(2));
            regions.rewards.fill(-0.01);
            Message { header, payload }
        }

        /// A message validation refuses (a reward outside the task's domain).
        fn bad(sequence: u64) -> Message {
            let mut message = Message::new(0.0, sequence);
            let layout = expectation().layout;
            layout.split_mut(&mut message.payload).unwrap().rewards[0] = 1e6;
            message
        }
    }

    impl ReceivedMessage for Message {
        fn view(&self, expectation: &Expectation) -> Result<TrajectoryView<'_>, MessageError> {
            validate(&self.header, &self.payload, expectation)
        }
    }

    /// A link that hands out the messages queued in `inbox`, all at once, and counts
    /// how often it was asked.
    #[derive(Clone, Default)]
    struct QueueLink {
        inbox: Rc<RefCell<Vec<Message>>>,
        receives: Rc<RefCell<usize>>,
    }

    impl LearnerLink for QueueLink {
        fn keep_weights_current(&mut self, _: u64, _: &[f32]) -> Result<()> {
            Ok(())
        }
        fn publish_weights(&mut self, _: u64, _: &[f32]) -> Result<()> {
            Ok(())
        }
        fn receive(&mut self, _: usize, round: &mut Round, _: &mut DropCounts) -> Result<()> {
            *self.receives.borrow_mut() += 1;
            round.extend(
                self.inbox
                    .borrow_mut()
                    .drain(..)
                    .map(|m| Box::new(m) as Box<dyn ReceivedMessage>),
            );
            Ok(())
        }
        fn actors(&self) -> LinkActors {
            LinkActors {
                label: "test",
                connected: 1,
                decoded: None,
            }
        }
        fn wait(&self, _: Duration) {}
        fn close(self: Box<Self>) -> Option<String> {
            None
        }
    }

    /// The visual tag of each slot of a ready trajectory batch.
    fn slot_tags(update: ReadyUpdate<'_>) -> Vec<f32> {
        let ReadyUpdate::Trajectories(batch) = update else {
            panic!("a trajectory run made a gradient update");
        };
        let e = expectation().layout.envs;
        let v = dims().visual_len;
        (0..batch.envs / e)
            .map(|slot| batch.visual[slot * e * v])
            .collect()
    }

    #[test]
    fn a_round_longer_than_an_update_stays_pending_for_the_next_one() {
        let link = QueueLink::default();
        let mut links: Vec<Box<dyn LearnerLink>> = vec![Box::new(link.clone())];
        let mut intake = Intake::new((3, 2), &dims(), 2, None);
        let expectation = expectation();

        link.inbox
            .borrow_mut()
            .extend([1.0, 2.0, 3.0].map(|tag| Message::new(tag / 8.0, tag as u64)));
        assert!(intake.receive(&mut links).unwrap());
        let first = intake
            .next_update(&expectation)
            .expect("two of three make an update");
        assert_eq!(slot_tags(first), [1.0 / 8.0, 2.0 / 8.0]);

        // The third is still pending: the next cycle works it off without receiving.
        link.inbox.borrow_mut().push(Message::new(4.0 / 8.0, 4));
        assert!(intake.receive(&mut links).unwrap());
        assert_eq!(
            *link.receives.borrow(),
            1,
            "received again with messages pending"
        );
        assert!(
            intake.next_update(&expectation).is_none(),
            "one message is half an update"
        );

        // Nothing pending now: the fourth is received and completes the update.
        assert!(intake.receive(&mut links).unwrap());
        assert_eq!(*link.receives.borrow(), 2);
        let second = intake.next_update(&expectation).expect("third and fourth");
        assert_eq!(slot_tags(second), [3.0 / 8.0, 4.0 / 8.0]);
        assert!(!intake.receive(&mut links).unwrap(), "nothing left");
        assert_eq!(intake.dropped.total(), 0);
        assert_eq!(intake.gaps.lost(), 0);
    }

    #[test]
    fn a_refused_message_is_counted_and_fills_no_slot() {
        let link = QueueLink::default();
        let mut links: Vec<Box<dyn LearnerLink>> = vec![Box::new(link.clone())];
        let mut intake = Intake::new((3, 2), &dims(), 2, None);
        let expectation = expectation();
        link.inbox.borrow_mut().extend([
            Message::new(0.25, 1),
            Message::bad(2),
            Message::new(0.5, 3),
        ]);
        assert!(intake.receive(&mut links).unwrap());
        let update = intake
            .next_update(&expectation)
            .expect("two valid messages");
        assert_eq!(slot_tags(update), [0.25, 0.5]);
        assert_eq!(intake.dropped.total(), 1);
        assert_eq!(intake.dropped.breakdown(), "out-of-domain 1");

        intake.count_rejected_update();
        assert_eq!(intake.dropped.total(), 3, "an update's two messages more");
    }
}
