//! The hand-written backward pass into a flat gradient buffer, the model's branch
//! included.

use super::branch::BranchCall;
use super::*;

impl<T: Real> Model<T> {
    /// Backward pass for the batch last run through [`Model::forward`] on `workspace`
    /// (pass the same `params` and `inputs`): given dL/d(logits) `[B, |A|]` and
    /// dL/d(values) `[B]`, accumulates dL/d(params) into `grads` (parameter layout).
    pub fn backward(
        &self,
        params: &[T],
        workspace: &mut Workspace<T>,
        inputs: ModelInputs<'_, T>,
        (d_logits, d_values): (&[T], &[T]),
        grads: &mut [T],
    ) -> Result<(), ModelError> {
        self.check_inputs(params, &inputs)?;
        let batch = inputs.batch;
        if workspace.forward_batch != Some(batch) {
            return Err(ModelError::NoMatchingForward {
                requested: batch,
                held: workspace.forward_batch,
            });
        }
        check_len("d_logits", batch * self.dims.num_actions, d_logits.len())?;
        check_len("d_values", batch, d_values.len())?;
        check_len("grads", self.layout.len(), grads.len())?;
        let ws = workspace;
        let (embed, hidden) = (self.sizes.embed, self.sizes.joint_hidden);
        let width = self.joint_width();

        // Heads: both feed d_hidden.
        ws.d_logits.copy_from_slice(d_logits);
        ws.d_values.copy_from_slice(d_values);
        let hidden_rows = RowMajor::new(&ws.hidden, batch, hidden);
        self.policy.backward(
            Par::Seq,
            params,
            (
                hidden_rows,
                RowMajor::new(&ws.logits_unused, 0, self.dims.num_actions),
            ),
            RowMajorMut::new(&mut ws.d_logits, batch, self.dims.num_actions),
            grads,
            Some((
                RowMajorMut::new(&mut ws.d_hidden, batch, hidden),
                Accum::Replace,
            )),
        );
        self.value.backward(
            Par::Seq,
            params,
            (hidden_rows, RowMajor::new(&ws.logits_unused, 0, 1)),
            RowMajorMut::new(&mut ws.d_values, batch, 1),
            grads,
            Some((
                RowMajorMut::new(&mut ws.d_hidden, batch, hidden),
                Accum::Add,
            )),
        );
        // Joint layer -> d_joint [B, width]
        self.joint.backward(
            self.par(batch * width * hidden),
            params,
            (RowMajor::new(&ws.joint_in, batch, width), hidden_rows),
            RowMajorMut::new(&mut ws.d_hidden, batch, hidden),
            grads,
            Some((
                RowMajorMut::new(&mut ws.d_joint, batch, width),
                Accum::Replace,
            )),
        );
        // Visual and semantic branches (their inputs are data: no input gradient).
        self.visual.backward(
            self.par(batch * self.dims.visual_len * embed),
            params,
            (
                RowMajor::new(inputs.visual, batch, self.dims.visual_len),
                RowMajor::columns(&ws.joint_in, batch, width, 0, embed),
            ),
            RowMajorMut::columns(&mut ws.d_joint, batch, width, 0, embed),
            grads,
            None,
        );
        self.semantic.backward(
            self.par(batch * self.dims.word_dim * embed),
            params,
            (
                RowMajor::new(&ws.target_words, batch, self.dims.word_dim),
                RowMajor::columns(&ws.joint_in, batch, width, embed, embed),
            ),
            RowMajorMut::columns(&mut ws.d_joint, batch, width, embed, embed),
            grads,
            None,
        );
        // The branch (graph or scores), from d_joint[:, 2E..]
        let branch_width = self.branch.joint_width();
        self.branch.backward(
            BranchCall {
                model: self,
                params,
                inputs,
            },
            &mut ws.branch,
            (
                RowMajor::columns(&ws.joint_in, batch, width, 2 * embed, branch_width),
                RowMajorMut::columns(&mut ws.d_joint, batch, width, 2 * embed, branch_width),
            ),
            grads,
        );
        Ok(())
    }
}
