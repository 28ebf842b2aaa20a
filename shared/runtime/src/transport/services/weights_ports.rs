//! The weights service's two ports: the learner's publisher and an actor's
//! subscriber (the wiring that creates them is [`super::Services`]).

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use std::time::Duration;

use super::super::TransportError;
use super::super::messages::{
    MessageError, WeightsExpectation, WeightsHeader, WeightsView, validate_weights,
};
use super::super::newest_weights::NewestWeights;
use super::super::shutdown::ShutdownFlag;
use super::{Ipc, Services, TransportNode, waited_until};

/// The learner's end of the weights service.
///
/// Trap (iceoryx2 0.10): a subscriber that appears after the last publish only gets the
/// history sample once the publisher sends again or calls `update_connections`; the
/// learner loop calls [`Self::update_connections`] every cycle so a (re)starting actor
/// gets the latest weights at once even while the learner waits for data.
#[derive(Debug)]
pub struct WeightsPublisher {
    pub(super) publisher: Publisher<Ipc, [f32], WeightsHeader>,
    pub(super) services: Services,
    pub(super) expectation: WeightsExpectation,
}

impl WeightsPublisher {
    /// Copies `params` into a loaned sample and publishes it as `policy_version`.
    /// Returns the number of actors that received it.
    pub fn publish(
        &mut self,
        policy_version: u64,
        params: &[f32],
    ) -> Result<usize, TransportError> {
        if params.len() != self.expectation.len {
            return Err(TransportError::WeightsLength {
                expected: self.expectation.len,
                got: params.len(),
            });
        }
        let service = &self.services.names.weights;
        let uninit = self
            .publisher
            .loan_slice_uninit(params.len())
            .map_err(|error| TransportError::Loan {
                service: service.clone(),
                message: error.to_string(),
            })?;
        let mut sample = uninit.write_from_slice(params);
        *sample.user_header_mut() =
            WeightsHeader::new(self.expectation.layout_hash, policy_version, params.len());
        sample.send().map_err(|error| TransportError::Send {
            service: service.clone(),
            message: error.to_string(),
        })
    }

    /// Connects new subscribers and delivers the history (latest weights) to them.
    pub fn update_connections(&self) -> Result<(), TransportError> {
        self.publisher
            .update_connections()
            .map_err(|error| TransportError::Connections {
                service: self.services.names.weights.clone(),
                message: error.to_string(),
            })
    }

    /// Actor subscribers registered on the service.
    pub fn subscriber_count(&self) -> usize {
        self.services.weights_subscriber_count()
    }
}

/// An actor's end of the weights service. Keeps its own copy of the newest valid
/// weights, so the shared-memory sample is released right after the copy.
#[derive(Debug)]
pub struct WeightsSubscriber {
    pub(super) subscriber: Subscriber<Ipc, [f32], WeightsHeader>,
    pub(super) services: Services,
    pub(super) expectation: WeightsExpectation,
    pub(super) newest: NewestWeights<MessageError>,
}

impl WeightsSubscriber {
    /// Drains every queued weights message; copies each valid one into this
    /// subscriber's buffer (the last one wins) and counts invalid ones. Returns the
    /// newest weights if any valid message arrived since the last call.
    pub fn latest(&mut self) -> Result<Option<WeightsView<'_>>, TransportError> {
        loop {
            let received = self
                .subscriber
                .receive()
                .map_err(|error| TransportError::Receive {
                    service: self.services.names.weights.clone(),
                    message: error.to_string(),
                })?;
            let Some(sample) = received else { break };
            match validate_weights(sample.user_header(), sample.payload(), &self.expectation) {
                Ok(weights) => self.newest.accept(weights),
                Err(error) => self.newest.reject(error),
            }
        }
        Ok(self.newest.take_update())
    }

    /// The newest valid weights received so far, if any.
    pub fn current(&self) -> Option<WeightsView<'_>> {
        self.newest.current()
    }

    /// Drains the queue and, until this subscriber holds weights, keeps waiting (at most
    /// `timeout`, or until shutdown). Returns the newest weights held, if any.
    pub fn wait_for_weights(
        &mut self,
        node: &TransportNode,
        timeout: Duration,
        shutdown: Option<&ShutdownFlag>,
    ) -> Result<Option<WeightsView<'_>>, TransportError> {
        let mut failure = None;
        waited_until(node, timeout, shutdown, || match self.latest() {
            Ok(_) => self.newest.current().is_some(),
            Err(error) => {
                failure = Some(error);
                true
            }
        });
        match failure {
            Some(error) => Err(error),
            None => Ok(self.current()),
        }
    }

    /// Invalid weights messages dropped so far.
    pub fn rejected(&self) -> u64 {
        self.newest.rejected()
    }

    /// Why the last invalid message was dropped.
    pub fn last_rejection(&self) -> Option<&MessageError> {
        self.newest.last_rejection()
    }
}
