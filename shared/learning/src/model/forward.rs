//! The batched forward pass: input checks, the A3C trunk and the graph branch, into a
//! reusable [`Workspace`].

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
        let (embed, width, word_dim) = (
            self.sizes.embed,
            joint_width(self.kind, &self.sizes),
            self.dims.word_dim,
        );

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
        // Graph branch (GCN) or score branch (A3C-scores) -> joint_in[:, 2E..3E]
        if let Some(branch) = &self.graph_branch {
            self.graph_forward(branch, params, ws, &inputs);
        }
        if let Some(branch) = &self.target_graph {
            self.target_graph_forward(branch, params, ws, &inputs);
        }
        if let Some(scores) = &self.scores_branch {
            scores.forward(
                self.par(batch * self.dims.scores_len * embed),
                params,
                self.score_rows(&inputs),
                RowMajorMut::columns(&mut ws.joint_in, batch, width, 2 * embed, embed),
            );
        }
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

    pub(super) fn graph_forward(
        &self,
        branch: &GraphBranch,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &ModelInputs<'_, T>,
    ) {
        let (batch, nodes) = (inputs.batch, self.dims.num_nodes);
        let (embed, hidden) = (self.sizes.embed, self.sizes.gcn_hidden);
        let width = joint_width(self.kind, &self.sizes);
        let graph = self.graph();
        // s [B, E] and Xw [N, E]
        branch.scores.forward(
            self.par(batch * self.dims.scores_len * embed),
            params,
            self.score_rows(inputs),
            RowMajorMut::new(&mut ws.score_embed, batch, embed),
        );
        // The batch-independent work: once per weights generation when the caller
        // vouches for one, else in every call.
        let key = ws.weights_key(params);
        if key.is_none() || ws.weights_work_of != key {
            branch.node_word.forward(
                self.par(nodes * self.dims.word_dim * embed),
                params,
                RowMajor::new(&self.node_words, nodes, self.dims.word_dim),
                RowMajorMut::new(&mut ws.node_embed, nodes, embed),
            );
            branch.gcn1.forward_node_term(
                self.par(nodes * embed * hidden),
                params,
                graph,
                &ws.node_embed,
                &mut ws.node_proj,
                &mut ws.node_term,
            );
            ws.weights_work_of = key;
        }
        // h1 [N, B, G]
        branch.gcn1.forward_with_node_term(
            self.par(nodes * embed * hidden),
            params,
            graph,
            GraphInputs {
                batch,
                score_embed: &ws.score_embed,
                node_embed: &ws.node_embed,
            },
            &mut ws.score_proj,
            &ws.node_term,
            &mut ws.h1,
        );
        // h2 [N, B, G]
        branch.gcn2.forward(
            self.par(nodes * batch * hidden * hidden),
            params,
            graph,
            NodeMajor {
                data: &ws.h1,
                batch,
                features: hidden,
            },
            &mut ws.product,
            &mut ws.h2,
        );
        // z [N, B]
        branch.gcn3.forward(
            self.par(nodes * batch * hidden),
            params,
            graph,
            NodeMajor {
                data: &ws.h2,
                batch,
                features: hidden,
            },
            &mut ws.product3,
            &mut ws.node_scores,
        );
        // graph_in [B, N] = z^T
        for node in 0..nodes {
            for sample in 0..batch {
                ws.graph_in[sample * nodes + node] = ws.node_scores[node * batch + sample];
            }
        }
        branch.graph.forward(
            self.par(batch * nodes * embed),
            params,
            RowMajor::new(&ws.graph_in, batch, nodes),
            RowMajorMut::columns(&mut ws.joint_in, batch, width, 2 * embed, embed),
        );
    }
}
