//! No branch: the A3C baseline and A3C-blind, whose joint input is the visual and
//! semantic embeddings alone *(paper §3.2)*.

use super::branch::{Branch, BranchCall};
use super::reuse::NodeRows;
use super::*;

/// Adds nothing to the trunk: no parameters, no joint-input block, no cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct NoBranch;

impl NoBranch {
    pub(super) fn declare<T: Real>(
        _layout: &mut ParamLayout,
        _dims: &ModelDims,
        _sizes: &ModelSizes,
    ) -> Box<dyn Branch<T>> {
        Box::new(NoBranch)
    }
}

impl<T: Real> Branch<T> for NoBranch {
    fn joint_width(&self) -> usize {
        0
    }

    fn prepare(&self, _model: &Model<T>, _work: &mut BranchWork, _batch: usize) {}

    fn forward(
        &self,
        _call: BranchCall<'_, T>,
        _weights: Option<WeightsKey>,
        _work: &mut BranchWork,
        _output: RowMajorMut<'_, T>,
    ) {
    }

    fn backward(
        &self,
        _call: BranchCall<'_, T>,
        _work: &mut BranchWork,
        _output: (RowMajor<'_, T>, RowMajorMut<'_, T>),
        _grads: &mut [T],
    ) {
    }

    fn store_step(&self, _gathered: &mut BranchWork, _step: &BranchWork, _rows: NodeRows) -> bool {
        true
    }

    fn flops_per_frame(&self, _dims: &ModelDims) -> (u64, u64) {
        (0, 0)
    }

    fn clone_box(&self) -> Box<dyn Branch<T>> {
        Box::new(*self)
    }
}
