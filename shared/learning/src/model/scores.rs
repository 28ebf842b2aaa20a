//! The detector-scores branch of A3C-scores: `s = ReLU(FC(scores [C] -> E))` as the
//! joint input's third block, the GCN's extra input without the graph (a control, so
//! that a GCN gain can be attributed).

use super::branch::{Branch, BranchCall};
use super::reuse::NodeRows;
use super::*;

/// `FC(scores [C] -> E)`, ReLU. Its input is data, so its backward has no input
/// gradient and it keeps no activations of its own (its output is the joint input's).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct ScoresBranch {
    scores: Dense,
}

impl ScoresBranch {
    pub(super) fn declare<T: Real>(
        layout: &mut ParamLayout,
        dims: &ModelDims,
        sizes: &ModelSizes,
    ) -> Box<dyn Branch<T>> {
        Box::new(ScoresBranch {
            scores: Dense::declare(
                layout,
                "scores",
                (dims.scores_len, sizes.embed),
                Activation::Relu,
                ParamInit::HeUniform,
            ),
        })
    }
}

impl<T: Real> Branch<T> for ScoresBranch {
    fn joint_width(&self) -> usize {
        self.scores.out_dim
    }

    fn prepare(&self, _model: &Model<T>, _work: &mut BranchWork, _batch: usize) {}

    fn forward(
        &self,
        call: BranchCall<'_, T>,
        _weights: Option<WeightsKey>,
        _work: &mut BranchWork,
        output: RowMajorMut<'_, T>,
    ) {
        let BranchCall {
            model,
            params,
            inputs,
        } = call;
        self.scores.forward(
            model.par(inputs.batch * self.scores.in_dim * self.scores.out_dim),
            params,
            model.score_rows(&inputs),
            output,
        );
    }

    fn backward(
        &self,
        call: BranchCall<'_, T>,
        _work: &mut BranchWork,
        (output, d_output): (RowMajor<'_, T>, RowMajorMut<'_, T>),
        grads: &mut [T],
    ) {
        let BranchCall {
            model,
            params,
            inputs,
        } = call;
        self.scores.backward(
            model.par(inputs.batch * self.scores.in_dim * self.scores.out_dim),
            params,
            (model.score_rows(&inputs), output),
            d_output,
            grads,
            None,
        );
    }

    fn store_step(&self, _gathered: &mut BranchWork, _step: &BranchWork, _rows: NodeRows) -> bool {
        true
    }

    fn flops_per_frame(&self, _dims: &ModelDims) -> (u64, u64) {
        // Its input is data: backward = weight gradient only, 1x forward.
        let scores = self.scores.forward_flops();
        (scores, scores)
    }

    fn clone_box(&self) -> Box<dyn Branch<T>> {
        Box::new(self.clone())
    }
}
