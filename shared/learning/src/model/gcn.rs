//! The paper's graph branch *(paper §4.2)*: a three-layer GCN over the knowledge
//! graph whose node inputs are the sample's score embedding beside each node's word
//! embedding.
//!
//! ```text
//! s        = ReLU(FC_s(scores [C] -> E))                      (the same for every node)
//! Xw       = ReLU(FC_w(word table [N, D] -> E))               (independent of the observation)
//! h0[n]    = [s, Xw[n]]                                       [N, 2E]
//! h1       = ReLU(Â h0 W1)  [N, G]     h2 = ReLU(Â h1 W2)  [N, G]     z = Â h2 W3  [N]
//! graph    = ReLU(FC(z [N] -> E))
//! ```
//! The last GCN layer is linear (see the module doc of [`super`]). Layer 1 is
//! factorised, `Â h0 W1 = (Â 1)(s W1_top) + Â (Xw W1_bottom)`: the node term
//! `Â (Xw W1_bottom)` and `Xw` depend on the weights only, so under the caller's
//! weights-generation promise they are computed once per generation
//! ([`Workspace::set_weights_generation`]).

use super::branch::{Branch, BranchCall, ConstantsRead};
use super::reuse::{NodeRows, copy_rows};
use super::*;

/// The GCN branch's layers.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct GcnBranch {
    /// FC_s: scores [C] -> E, ReLU.
    scores: Dense,
    /// FC_w: node word vector [D] -> E, ReLU.
    node_word: Dense,
    /// GCN layer 1: [2E] -> G, ReLU.
    gcn1: GraphInputConv,
    /// GCN layer 2: G -> G, ReLU.
    gcn2: GraphConv,
    /// GCN layer 3: G -> 1, linear.
    gcn3: GraphConv,
    /// FC: [N] -> E, ReLU.
    graph: Dense,
    /// E.
    embed: usize,
    /// G.
    hidden: usize,
}

impl GcnBranch {
    pub(super) fn declare<T: Real>(
        layout: &mut ParamLayout,
        dims: &ModelDims,
        sizes: &ModelSizes,
    ) -> Box<dyn Branch<T>> {
        let (embed, hidden) = (sizes.embed, sizes.gcn_hidden);
        let relu = Activation::Relu;
        Box::new(GcnBranch {
            scores: Dense::declare(
                layout,
                "scores",
                (dims.scores_len, embed),
                relu,
                ParamInit::HeUniform,
            ),
            node_word: Dense::declare(
                layout,
                "node_word",
                (dims.word_dim, embed),
                relu,
                ParamInit::HeUniform,
            ),
            gcn1: GraphInputConv::declare(layout, "gcn1", embed, hidden),
            gcn2: GraphConv::declare(layout, "gcn2", (hidden, hidden), relu, ParamInit::HeUniform),
            gcn3: GraphConv::declare(
                layout,
                "gcn3",
                (hidden, 1),
                Activation::Identity,
                ParamInit::XavierUniform { gain: 1.0 },
            ),
            graph: Dense::declare(
                layout,
                "graph",
                (dims.num_nodes, embed),
                relu,
                ParamInit::HeUniform,
            ),
            embed,
            hidden,
        })
    }
}

/// The GCN branch's activations and gradients.
#[derive(Clone, Debug, Default)]
struct GcnWork<T> {
    /// Which weights `node_embed`, `node_proj` and `node_term` hold the
    /// batch-independent work for; `None`: nothing reusable.
    node_terms_of: Option<WeightsKey>,
    /// [B, E]
    score_embed: Vec<T>,
    /// [N, E]
    node_embed: Vec<T>,
    /// [B, G]
    score_proj: Vec<T>,
    /// [N, G]
    node_proj: Vec<T>,
    /// [N, G]
    node_term: Vec<T>,
    /// [N, B, G]
    h1: Vec<T>,
    /// [N, B, G]
    product: Vec<T>,
    /// [N, B, G]
    h2: Vec<T>,
    /// [N, B]
    product3: Vec<T>,
    /// [N, B]: the GCN's output z.
    node_scores: Vec<T>,
    /// [B, N]: z transposed, the input of FC(N -> E).
    graph_in: Vec<T>,
    /// [B, N]
    d_graph_in: Vec<T>,
    /// [N, B]
    d_node_scores: Vec<T>,
    /// [N, B, G]
    d_h2: Vec<T>,
    /// [N, B, G]
    d_h1: Vec<T>,
    /// [B, E]
    d_score_embed: Vec<T>,
    /// [N, E]
    d_node_embed: Vec<T>,
}

impl<T: Real> Branch<T> for GcnBranch {
    fn joint_width(&self) -> usize {
        self.embed
    }

    fn constants_read(&self) -> ConstantsRead {
        ConstantsRead {
            adjacency: true,
            node_detectors: false,
        }
    }

    fn nonzero_widths(&self) -> Vec<(&'static str, usize)> {
        vec![("gcn_hidden", self.hidden)]
    }

    fn reuses_weights_work(&self) -> bool {
        true
    }

    fn prepare(&self, model: &Model<T>, work: &mut BranchWork, batch: usize) {
        let work = work.get_mut::<GcnWork<T>>();
        let (nodes, embed, hidden) = (model.dims.num_nodes, self.embed, self.hidden);
        if work.node_embed.len() != nodes * embed || work.node_term.len() != nodes * hidden {
            work.node_terms_of = None;
        }
        let resize = |buffer: &mut Vec<T>, len: usize| buffer.resize(len, T::default());
        resize(&mut work.score_embed, batch * embed);
        resize(&mut work.node_embed, nodes * embed);
        resize(&mut work.score_proj, batch * hidden);
        resize(&mut work.node_proj, nodes * hidden);
        resize(&mut work.node_term, nodes * hidden);
        for buffer in [
            &mut work.h1,
            &mut work.product,
            &mut work.h2,
            &mut work.d_h1,
            &mut work.d_h2,
        ] {
            resize(buffer, nodes * batch * hidden);
        }
        for buffer in [
            &mut work.product3,
            &mut work.node_scores,
            &mut work.graph_in,
            &mut work.d_graph_in,
            &mut work.d_node_scores,
        ] {
            resize(buffer, nodes * batch);
        }
        resize(&mut work.d_score_embed, batch * embed);
        resize(&mut work.d_node_embed, nodes * embed);
    }

    fn forward(
        &self,
        call: BranchCall<'_, T>,
        weights: Option<WeightsKey>,
        work: &mut BranchWork,
        output: RowMajorMut<'_, T>,
    ) {
        let BranchCall {
            model,
            params,
            inputs,
        } = call;
        let work = work.get_mut::<GcnWork<T>>();
        let (batch, nodes) = (inputs.batch, model.dims.num_nodes);
        let (embed, hidden) = (self.embed, self.hidden);
        let graph = model.graph();
        // s [B, E] and Xw [N, E]
        self.scores.forward(
            model.par(batch * model.dims.scores_len * embed),
            params,
            model.score_rows(&inputs),
            RowMajorMut::new(&mut work.score_embed, batch, embed),
        );
        // The batch-independent work: once per weights generation when the caller
        // vouches for one, else in every call.
        if weights.is_none() || work.node_terms_of != weights {
            self.node_word.forward(
                model.par(nodes * model.dims.word_dim * embed),
                params,
                RowMajor::new(&model.node_words, nodes, model.dims.word_dim),
                RowMajorMut::new(&mut work.node_embed, nodes, embed),
            );
            self.gcn1.forward_node_term(
                model.par(nodes * embed * hidden),
                params,
                graph,
                &work.node_embed,
                &mut work.node_proj,
                &mut work.node_term,
            );
            work.node_terms_of = weights;
        }
        // h1 [N, B, G]
        self.gcn1.forward_with_node_term(
            model.par(nodes * embed * hidden),
            params,
            graph,
            GraphInputs {
                batch,
                score_embed: &work.score_embed,
                node_embed: &work.node_embed,
            },
            &mut work.score_proj,
            &work.node_term,
            &mut work.h1,
        );
        // h2 [N, B, G]
        self.gcn2.forward(
            model.par(nodes * batch * hidden * hidden),
            params,
            graph,
            NodeMajor {
                data: &work.h1,
                batch,
                features: hidden,
            },
            &mut work.product,
            &mut work.h2,
        );
        // z [N, B]
        self.gcn3.forward(
            model.par(nodes * batch * hidden),
            params,
            graph,
            NodeMajor {
                data: &work.h2,
                batch,
                features: hidden,
            },
            &mut work.product3,
            &mut work.node_scores,
        );
        // graph_in [B, N] = z^T
        for node in 0..nodes {
            for sample in 0..batch {
                work.graph_in[sample * nodes + node] = work.node_scores[node * batch + sample];
            }
        }
        self.graph.forward(
            model.par(batch * nodes * embed),
            params,
            RowMajor::new(&work.graph_in, batch, nodes),
            output,
        );
    }

    fn backward(
        &self,
        call: BranchCall<'_, T>,
        work: &mut BranchWork,
        (output, d_output): (RowMajor<'_, T>, RowMajorMut<'_, T>),
        grads: &mut [T],
    ) {
        let BranchCall {
            model,
            params,
            inputs,
        } = call;
        let work = work.get_mut::<GcnWork<T>>();
        // The backward overwrites the node buffers with gradients.
        work.node_terms_of = None;
        let (batch, nodes) = (inputs.batch, model.dims.num_nodes);
        let (embed, hidden) = (self.embed, self.hidden);
        let graph = model.graph();
        // FC(N -> E): d_graph_in [B, N], then transpose into dz [N, B]
        self.graph.backward(
            model.par(batch * nodes * embed),
            params,
            (RowMajor::new(&work.graph_in, batch, nodes), output),
            d_output,
            grads,
            Some((
                RowMajorMut::new(&mut work.d_graph_in, batch, nodes),
                Accum::Replace,
            )),
        );
        for node in 0..nodes {
            for sample in 0..batch {
                work.d_node_scores[node * batch + sample] = work.d_graph_in[sample * nodes + node];
            }
        }
        // GCN layer 3 -> d_h2
        self.gcn3.backward(
            model.par(nodes * batch * hidden),
            params,
            graph,
            (
                NodeMajor {
                    data: &work.h2,
                    batch,
                    features: hidden,
                },
                &work.node_scores,
            ),
            GraphConvGrads {
                d_output: &mut work.d_node_scores,
                scratch: &mut work.product3,
                grads,
                d_input: Some(&mut work.d_h2),
            },
        );
        // GCN layer 2 -> d_h1
        self.gcn2.backward(
            model.par(nodes * batch * hidden * hidden),
            params,
            graph,
            (
                NodeMajor {
                    data: &work.h1,
                    batch,
                    features: hidden,
                },
                &work.h2,
            ),
            GraphConvGrads {
                d_output: &mut work.d_h2,
                scratch: &mut work.product,
                grads,
                d_input: Some(&mut work.d_h1),
            },
        );
        // GCN layer 1 -> ds [B, E], dXw [N, E]
        self.gcn1.backward(
            model.par(nodes * embed * hidden),
            params,
            graph,
            (
                GraphInputs {
                    batch,
                    score_embed: &work.score_embed,
                    node_embed: &work.node_embed,
                },
                &work.h1,
            ),
            GraphInputScratch {
                score_proj: &mut work.score_proj,
                node_proj: &mut work.node_proj,
                node_term: &mut work.node_term,
            },
            GraphInputGrads {
                d_output: &mut work.d_h1,
                grads,
                d_score_embed: &mut work.d_score_embed,
                d_node_embed: &mut work.d_node_embed,
            },
        );
        // FC_s and FC_w (inputs are data and constants: no input gradient)
        self.scores.backward(
            model.par(batch * model.dims.scores_len * embed),
            params,
            (
                model.score_rows(&inputs),
                RowMajor::new(&work.score_embed, batch, embed),
            ),
            RowMajorMut::new(&mut work.d_score_embed, batch, embed),
            grads,
            None,
        );
        self.node_word.backward(
            model.par(nodes * model.dims.word_dim * embed),
            params,
            (
                RowMajor::new(&model.node_words, nodes, model.dims.word_dim),
                RowMajor::new(&work.node_embed, nodes, embed),
            ),
            RowMajorMut::new(&mut work.d_node_embed, nodes, embed),
            grads,
            None,
        );
    }

    fn store_step(&self, gathered: &mut BranchWork, step: &BranchWork, rows: NodeRows) -> bool {
        let Some(step) = step.get::<GcnWork<T>>() else {
            return false;
        };
        let gathered = gathered.get_mut::<GcnWork<T>>();
        let (t, batch) = (rows.t, rows.batch);
        if t == 0 {
            // Batch-independent: the same in every step of one set of weights.
            gathered.node_embed.copy_from_slice(&step.node_embed);
        }
        copy_rows(
            &mut gathered.score_embed,
            &step.score_embed,
            self.embed,
            t,
            batch,
        );
        copy_rows(&mut gathered.graph_in, &step.graph_in, rows.nodes, t, batch);
        rows.copy(&mut gathered.node_scores, &step.node_scores, 1);
        rows.copy(&mut gathered.h1, &step.h1, self.hidden);
        rows.copy(&mut gathered.h2, &step.h2, self.hidden);
        // Nothing gathered is a node-term cache for any weights.
        gathered.node_terms_of = None;
        true
    }

    fn flops_per_frame(&self, dims: &ModelDims) -> (u64, u64) {
        let fc = |inputs: usize, outputs: usize| 2 * (inputs * outputs) as u64;
        let (nodes, embed, gcn) = (dims.num_nodes, self.embed, self.hidden);
        let scores = fc(dims.scores_len, embed);
        // Layer 1 per sample: P = s W_top; the sum a P + Q (not a GEMM) is not counted.
        let layer1 = fc(embed, gcn);
        let layer2 = fc(nodes * gcn, gcn) + fc(nodes * nodes, gcn);
        let layer3 = fc(nodes * gcn, 1) + fc(nodes * nodes, 1);
        let graph_fc = fc(nodes, embed);
        let forward = scores + layer1 + layer2 + layer3 + graph_fc;
        // Layer 1 backward: dP = a^T dZ (N G), dW_top (E G), ds (E G).
        let layer1_backward = fc(nodes, gcn) + 2 * layer1;
        let backward = scores + layer1_backward + 2 * (layer2 + layer3 + graph_fc);
        (forward, backward)
    }

    fn flops_per_call(&self, dims: &ModelDims) -> (u64, u64) {
        let (nodes, embed, gcn) = (dims.num_nodes, self.embed, self.hidden);
        let node_word = 2 * (nodes * dims.word_dim * embed) as u64;
        let node_proj = 2 * (nodes * embed * gcn) as u64;
        let node_term = 2 * (nodes * nodes * gcn) as u64;
        (
            node_word + node_term + node_proj,
            node_word + node_term + 2 * node_proj,
        )
    }

    fn clone_box(&self) -> Box<dyn Branch<T>> {
        Box::new(self.clone())
    }
}
