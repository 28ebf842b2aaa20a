//! The hand-written backward pass into a flat gradient buffer, the graph branch's
//! included.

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
        // The graph branch's backward overwrites the node buffers with gradients.
        ws.weights_work_of = None;
        let (embed, hidden) = (self.sizes.embed, self.sizes.joint_hidden);
        let width = joint_width(self.kind, &self.sizes);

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
        if let Some(branch) = &self.graph_branch {
            self.graph_backward(branch, params, ws, &inputs, grads);
        }
        if let Some(branch) = &self.target_graph {
            self.target_graph_backward(branch, params, ws, &inputs, grads);
        }
        if let Some(scores) = &self.scores_branch {
            scores.backward(
                self.par(batch * self.dims.scores_len * embed),
                params,
                (
                    self.score_rows(&inputs),
                    RowMajor::columns(&ws.joint_in, batch, width, 2 * embed, embed),
                ),
                RowMajorMut::columns(&mut ws.d_joint, batch, width, 2 * embed, embed),
                grads,
                None,
            );
        }
        Ok(())
    }

    pub(super) fn graph_backward(
        &self,
        branch: &GraphBranch,
        params: &[T],
        ws: &mut Workspace<T>,
        inputs: &ModelInputs<'_, T>,
        grads: &mut [T],
    ) {
        let (batch, nodes) = (inputs.batch, self.dims.num_nodes);
        let (embed, hidden) = (self.sizes.embed, self.sizes.gcn_hidden);
        let width = joint_width(self.kind, &self.sizes);
        let graph = self.graph();
        // FC(N -> E): d_graph_in [B, N], then transpose into dz [N, B]
        branch.graph.backward(
            self.par(batch * nodes * embed),
            params,
            (
                RowMajor::new(&ws.graph_in, batch, nodes),
                RowMajor::columns(&ws.joint_in, batch, width, 2 * embed, embed),
            ),
            RowMajorMut::columns(&mut ws.d_joint, batch, width, 2 * embed, embed),
            grads,
            Some((
                RowMajorMut::new(&mut ws.d_graph_in, batch, nodes),
                Accum::Replace,
            )),
        );
        for node in 0..nodes {
            for sample in 0..batch {
                ws.d_node_scores[node * batch + sample] = ws.d_graph_in[sample * nodes + node];
            }
        }
        // GCN layer 3 -> d_h2
        branch.gcn3.backward(
            self.par(nodes * batch * hidden),
            params,
            graph,
            (
                NodeMajor {
                    data: &ws.h2,
                    batch,
                    features: hidden,
                },
                &ws.node_scores,
            ),
            GraphConvGrads {
                d_output: &mut ws.d_node_scores,
                scratch: &mut ws.product3,
                grads,
                d_input: Some(&mut ws.d_h2),
            },
        );
        // GCN layer 2 -> d_h1
        branch.gcn2.backward(
            self.par(nodes * batch * hidden * hidden),
            params,
            graph,
            (
                NodeMajor {
                    data: &ws.h1,
                    batch,
                    features: hidden,
                },
                &ws.h2,
            ),
            GraphConvGrads {
                d_output: &mut ws.d_h2,
                scratch: &mut ws.product,
                grads,
                d_input: Some(&mut ws.d_h1),
            },
        );
        // GCN layer 1 -> ds [B, E], dXw [N, E]
        branch.gcn1.backward(
            self.par(nodes * embed * hidden),
            params,
            graph,
            (
                GraphInputs {
                    batch,
                    score_embed: &ws.score_embed,
                    node_embed: &ws.node_embed,
                },
                &ws.h1,
            ),
            GraphInputScratch {
                score_proj: &mut ws.score_proj,
                node_proj: &mut ws.node_proj,
                node_term: &mut ws.node_term,
            },
            GraphInputGrads {
                d_output: &mut ws.d_h1,
                grads,
                d_score_embed: &mut ws.d_score_embed,
                d_node_embed: &mut ws.d_node_embed,
            },
        );
        // FC_s and FC_w (inputs are data and constants: no input gradient)
        branch.scores.backward(
            self.par(batch * self.dims.scores_len * embed),
            params,
            (
                self.score_rows(inputs),
                RowMajor::new(&ws.score_embed, batch, embed),
            ),
            RowMajorMut::new(&mut ws.d_score_embed, batch, embed),
            grads,
            None,
        );
        branch.node_word.backward(
            self.par(nodes * self.dims.word_dim * embed),
            params,
            (
                RowMajor::new(&self.node_words, nodes, self.dims.word_dim),
                RowMajor::new(&ws.node_embed, nodes, embed),
            ),
            RowMajorMut::new(&mut ws.d_node_embed, nodes, embed),
            grads,
            None,
        );
    }
}
