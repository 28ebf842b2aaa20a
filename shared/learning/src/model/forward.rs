//! The batched forward pass: input checks, the A3C trunk and the model's branch, into
//! a reusable [`Workspace`].

use super::branch::BranchCall;
use super::*;

impl<T: Real> Model<T> {
    pub(super) fn par(&self, macs: usize) -> Par {
        if self.threads > 1 && macs >= PARALLEL_MIN_MACS {
            Par::rayon(self.threads)
        } else {
            Par::Seq
        }
    }

    pub(super) fn check_inputs(
        &self,
        params: &[T],
        inputs: &ModelInputs<'_, T>,
    ) -> Result<(), ModelError> {
        self.layout.check_len(params.len())?;
        let batch = inputs.batch;
        if batch == 0 {
            return Err(ModelError::EmptyBatch);
        }
        check_len(
            "inputs.visual",
            batch * self.dims.visual_len,
            inputs.visual.len(),
        )?;
        if self.kind.uses_scores() {
            check_len(
                "inputs.scores",
                batch * self.dims.detections_len(),
                inputs.scores.len(),
            )?;
        }
        check_len("inputs.targets", batch, inputs.targets.len())?;
        if let Some((sample, &target)) = inputs
            .targets
            .iter()
            .enumerate()
            .find(|(_, target)| **target as usize >= self.dims.num_nodes)
        {
            return Err(ModelError::TargetOutOfRange {
                sample,
                target,
                num_nodes: self.dims.num_nodes,
            });
        }
        Ok(())
    }

    /// Batched forward pass: writes `logits [B, |A|]` and `values [B]`, keeping every
    /// activation in `workspace` for [`Model::backward`]. Does not allocate once the
    /// workspace has seen a batch this large.
    pub fn forward(
        &self,
        params: &[T],
        workspace: &mut Workspace<T>,
        inputs: ModelInputs<'_, T>,
        outputs: ModelOutputs<'_, T>,
    ) -> Result<(), ModelError> {
        self.check_inputs(params, &inputs)?;
        let batch = inputs.batch;
        check_len(
            "outputs.logits",
            batch * self.dims.num_actions,
            outputs.logits.len(),
        )?;
        check_len("outputs.values", batch, outputs.values.len())?;
        let ws = workspace;
        ws.prepare(self, batch);
        let (embed, width, word_dim) = (self.sizes.embed, self.joint_width(), self.dims.word_dim);

        // Visual branch -> joint_in[:, 0..E]
        self.visual.forward(
            self.par(batch * self.dims.visual_len * embed),
            params,
            RowMajor::new(inputs.visual, batch, self.dims.visual_len),
            RowMajorMut::columns(&mut ws.joint_in, batch, width, 0, embed),
        );
        // Semantic branch -> joint_in[:, E..2E] (A3C-blind: the word is zeros)
        for (row, &target) in ws
            .target_words
            .chunks_exact_mut(word_dim)
            .zip(inputs.targets)
        {
            if !self.kind.knows_target() {
                row.fill(T::default());
            } else {
                let start = target as usize * word_dim;
                row.copy_from_slice(&self.node_words[start..start + word_dim]);
            }
        }
        self.semantic.forward(
            self.par(batch * word_dim * embed),
            params,
            RowMajor::new(&ws.target_words, batch, word_dim),
            RowMajorMut::columns(&mut ws.joint_in, batch, width, embed, embed),
        );
        // The branch (graph or scores) -> joint_in[:, 2E..]
        let weights = ws.weights_key(params);
        self.branch.forward(
            BranchCall {
                model: self,
                params,
                inputs,
            },
            weights,
            &mut ws.branch,
            RowMajorMut::columns(
                &mut ws.joint_in,
                batch,
                width,
                2 * embed,
                self.branch.joint_width(),
            ),
        );
        // Joint layer and heads
        let hidden = self.sizes.joint_hidden;
        self.joint.forward(
            self.par(batch * width * hidden),
            params,
            RowMajor::new(&ws.joint_in, batch, width),
            RowMajorMut::new(&mut ws.hidden, batch, hidden),
        );
        let hidden_rows = RowMajor::new(&ws.hidden, batch, hidden);
        self.policy.forward(
            Par::Seq,
            params,
            hidden_rows,
            RowMajorMut::new(outputs.logits, batch, self.dims.num_actions),
        );
        self.value.forward(
            Par::Seq,
            params,
            hidden_rows,
            RowMajorMut::new(outputs.values, batch, 1),
        );
        ws.forward_batch = Some(batch);
        Ok(())
    }

    /// The C scores of each sample's detector readings (the first block of its row).
    pub(super) fn score_rows<'a>(&self, inputs: &ModelInputs<'a, T>) -> RowMajor<'a, T> {
        RowMajor::columns(
            inputs.scores,
            inputs.batch,
            self.dims.detections_len(),
            0,
            self.dims.scores_len,
        )
    }

    pub(super) fn graph(&self) -> Graph<'_, T> {
        Graph {
            adj_norm: &self.adj_norm,
            adj_row_sums: &self.adj_row_sums,
            nodes: self.dims.num_nodes,
        }
    }
}
