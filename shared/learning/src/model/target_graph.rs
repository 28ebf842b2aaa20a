//! The target-conditioned graph branch of TC-GCN: per-node evidence and the target
//! flag in every node, GCN layers whose weights every node shares, and a readout that
//! does not depend on node order (see the module doc of [`super`] and docs/MODEL.md).
//!
//! Per node `n` and sample `b` the raw features are ([`NODE_EVIDENCE`] of them)
//! ```text
//! r[n,b] = [score, has_detector, sin bearing, cos bearing, distance, is_target, cos(word n, word target)]
//! ```
//! read from the detector readings (`[B, 4C]`: scores, then the bearing sine, cosine
//! and distance of each score's ray) through the node's own detector (zeros, and a
//! distance of 1, for a node without one). With `Xw = ReLU(FC(word table [N, D] -> W))`
//! and `Â` the normalised adjacency:
//! ```text
//! h1      = ReLU(Â ([r, Xw] W1) + b1)                                   [N, B, G]
//! h_l     = h_{l-1} + ReLU(Â ([h_{l-1}, is_target, cos] W_l) + b_l)     l = 2, 3
//! t[b]    = h3[target_b, b]                    (the target node's features)
//! α[.,b]  = softmax_n(h3[n,b] · (t[b] W_q + b_q) / √G)
//! a[b]    = Σ_n α[n,b] h3[n,b]                 (attention pooling keyed on the target)
//! m[b]    = max_n h3[n,b]                       (elementwise)
//! graph   = ReLU(FC([t, a, m] 3G -> E))
//! ```
//! TC-GCN-self ([`NodeUpdate::SelfAndNeighbours`]) adds to every layer's
//! pre-activation the node's own input through a weight of its own, `X_l W_l^self`
//! (no bias), so a node's evidence is not averaged with its neighbours' by Â's
//! self-loop: with `Â` alone a novel target's node reads, in part, its anchor's
//! detector, and the policy stops at the anchor.
//!
//! No parameter belongs to a node index: permuting the nodes (graph, word table,
//! detector map and target together) leaves the output unchanged, and what is learnt
//! on known targets applies as it is when the flag moves to a novel one.
//!
//! Nothing here depends on the caller's weights-generation promise: the node word
//! embedding is recomputed in every call (`N D W` multiply-adds, a few thousand), so no
//! cached value can leak from one batch's targets into another's.

use std::ops::Range;

use super::adjacency::{Transpose, mat, mat_mut};
use super::branch::{Branch, BranchCall, ConstantsRead};
use super::reuse::{NodeRows, copy_rows};
use super::*;

/// Raw per-node features before the word embedding: score, has-detector bit, bearing
/// sine, bearing cosine, distance, is-target flag, cosine to the target's word.
pub const NODE_EVIDENCE: usize = 7;

/// Per-sample features fed again to every layer after the first: the is-target flag and
/// the cosine to the target's word.
const TARGET_FEATURES: usize = 2;

/// Number of graph layers (the first plus two residual ones).
const LAYERS: usize = 3;

/// The layers of the target-conditioned graph branch.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct TargetGraphBranch {
    /// FC: node word vector [D] -> W, ReLU, shared by all nodes.
    node_word: Dense,
    /// Per layer: weight `[in, G]` and bias `[G]` (identity here; the propagation by Â,
    /// the bias and the ReLU are applied around it). Layer 1's input is
    /// `NODE_EVIDENCE + W` wide, the others' `G + 2`.
    layers: Vec<Dense>,
    /// Per layer, for [`NodeUpdate::SelfAndNeighbours`]: `W_l^self`, `[in, G]`, in
    /// the layout after the layer's own weight and bias (empty for `Mixed`).
    self_weights: Vec<Range<usize>>,
    /// The attention query from the target node's features, `[G] -> [G]`.
    query: Dense,
    /// FC: [t, a, m] 3G -> E, ReLU.
    readout: Dense,
    /// G.
    hidden: usize,
    /// W.
    word_embed: usize,
    /// How a layer combines a node's own features with its neighbours'.
    update: NodeUpdate,
}

/// Width W of the node word embedding for a node width G.
fn word_embed_width(node_hidden: usize) -> usize {
    (node_hidden / 4).max(1)
}

impl TargetGraphBranch {
    /// Declares the branch whose layers update nodes by `update` (TC-GCN: `Mixed`,
    /// TC-GCN-self: `SelfAndNeighbours`).
    pub(super) fn declare<T: Real>(
        layout: &mut ParamLayout,
        dims: &ModelDims,
        sizes: &ModelSizes,
        update: NodeUpdate,
    ) -> Box<dyn Branch<T>> {
        let hidden = sizes.node_hidden;
        let word_embed = word_embed_width(hidden);
        let node_word = Dense::declare(
            layout,
            "node_word",
            (dims.word_dim, word_embed),
            Activation::Relu,
            ParamInit::HeUniform,
        );
        let mut self_weights = Vec::new();
        let layers = (0..LAYERS)
            .map(|layer| {
                let in_dim = if layer == 0 {
                    NODE_EVIDENCE + word_embed
                } else {
                    hidden + TARGET_FEATURES
                };
                let name = format!("tc{}", layer + 1);
                let dense = Dense::declare(
                    layout,
                    &name,
                    (in_dim, hidden),
                    Activation::Identity,
                    ParamInit::HeUniform,
                );
                if update == NodeUpdate::SelfAndNeighbours {
                    self_weights.push(layout.push(
                        &format!("{name}.self_weight"),
                        &[in_dim, hidden],
                        ParamInit::HeUniform,
                    ));
                }
                dense
            })
            .collect();
        let query = Dense::declare(
            layout,
            "query",
            (hidden, hidden),
            Activation::Identity,
            ParamInit::XavierUniform { gain: 1.0 },
        );
        let readout = Dense::declare(
            layout,
            "readout",
            (3 * hidden, sizes.embed),
            Activation::Relu,
            ParamInit::HeUniform,
        );
        Box::new(TargetGraphBranch {
            node_word,
            layers,
            self_weights,
            query,
            readout,
            hidden,
            word_embed,
            update,
        })
    }

    fn layer_in(&self, layer: usize) -> usize {
        self.layers[layer].in_dim
    }

    /// Layer `layer`'s `W^self`, if the node update has one.
    fn self_weight(&self, layer: usize) -> Option<&Range<usize>> {
        self.self_weights.get(layer)
    }
}

/// The branch's activations and gradients, kept between calls.
#[derive(Clone, Debug, Default)]
struct TargetGraphWork<T> {
    /// [N, W]: the node word embedding.
    node_embed: Vec<T>,
    /// [N, B, NODE_EVIDENCE + W]: layer 1's input.
    x0: Vec<T>,
    /// Per layer, [N, B, G + 2]: h_l with the flag and the cosine beside it.
    h: Vec<Vec<T>>,
    /// Per layer, [N, B, G]: ReLU(pre-activation), the residual increment.
    increment: Vec<Vec<T>>,
    /// [N, B, G]: scratch for X W and, backward, for Âᵀ d_pre.
    product: Vec<T>,
    /// [N, B, G]: dL/d(pre-activation) of the layer being differentiated.
    d_pre: Vec<T>,
    /// [B, G]: the target node's features t.
    target_feat: Vec<T>,
    /// [B, G]: the attention query.
    query: Vec<T>,
    /// [B, N]: attention weights.
    attention: Vec<T>,
    /// [B, G]: node of the maximum per feature.
    argmax: Vec<usize>,
    /// [B, 3G]: [t, a, m].
    readout_in: Vec<T>,
    /// [B, 3G]
    d_readout_in: Vec<T>,
    /// [B, G]
    d_target_feat: Vec<T>,
    /// [B, G]
    d_query: Vec<T>,
    /// [B, N]: dL/dα.
    d_attention: Vec<T>,
    /// [N, B, G]: dL/dh of the layer being differentiated.
    d_h: Vec<T>,
    /// [N, B, max(in)]: dL/d(layer input).
    d_input: Vec<T>,
    /// [N, W]
    d_node_embed: Vec<T>,
}

impl<T: Real> TargetGraphWork<T> {
    fn prepare(&mut self, branch: &TargetGraphBranch, nodes: usize, batch: usize) {
        let zero = T::default();
        let g = branch.hidden;
        let resize = |buffer: &mut Vec<T>, len: usize| buffer.resize(len, zero);
        resize(&mut self.node_embed, nodes * branch.word_embed);
        resize(&mut self.x0, nodes * batch * branch.layer_in(0));
        self.h.resize_with(LAYERS, Vec::new);
        self.increment.resize_with(LAYERS, Vec::new);
        for layer in 0..LAYERS {
            resize(&mut self.h[layer], nodes * batch * (g + TARGET_FEATURES));
            resize(&mut self.increment[layer], nodes * batch * g);
        }
        resize(&mut self.product, nodes * batch * g);
        resize(&mut self.d_pre, nodes * batch * g);
        for buffer in [
            &mut self.target_feat,
            &mut self.query,
            &mut self.d_target_feat,
            &mut self.d_query,
        ] {
            resize(buffer, batch * g);
        }
        resize(&mut self.attention, batch * nodes);
        resize(&mut self.d_attention, batch * nodes);
        self.argmax.resize(batch * g, 0);
        resize(&mut self.readout_in, batch * 3 * g);
        resize(&mut self.d_readout_in, batch * 3 * g);
        resize(&mut self.d_h, nodes * batch * g);
        let widest = (0..LAYERS).map(|l| branch.layer_in(l)).max().unwrap_or(0);
        resize(&mut self.d_input, nodes * batch * widest);
        resize(&mut self.d_node_embed, nodes * branch.word_embed);
    }
}

impl<T: Real> TargetGraphWork<T> {
    /// Gathers one rollout step's activations (`step`, after a forward over
    /// `rows.batch` samples) into their rows of this work, prepared for `rows.total`
    /// samples (see [`super::reuse`]).
    fn store_step(
        &mut self,
        step: &TargetGraphWork<T>,
        branch: &TargetGraphBranch,
        rows: NodeRows,
    ) {
        let (g, t, batch) = (branch.hidden, rows.t, rows.batch);
        if t == 0 {
            // Batch-independent: the same in every step of one set of weights.
            self.node_embed.copy_from_slice(&step.node_embed);
        }
        rows.copy(&mut self.x0, &step.x0, branch.layer_in(0));
        for layer in 0..LAYERS {
            rows.copy(&mut self.h[layer], &step.h[layer], g + TARGET_FEATURES);
            rows.copy(&mut self.increment[layer], &step.increment[layer], g);
        }
        copy_rows(&mut self.target_feat, &step.target_feat, g, t, batch);
        copy_rows(&mut self.query, &step.query, g, t, batch);
        copy_rows(&mut self.attention, &step.attention, rows.nodes, t, batch);
        copy_rows(&mut self.argmax, &step.argmax, g, t, batch);
        copy_rows(&mut self.readout_in, &step.readout_in, 3 * g, t, batch);
    }
}

/// Cosine similarity of every pair of rows of `words` (`[N, D]`), `[N, N]`; a zero
/// row has cosine 0 with everything.
pub(super) fn word_cosines<T: Real>(words: &[T], nodes: usize) -> Vec<T> {
    let dim = words.len() / nodes.max(1);
    let norm = |row: &[T]| row.iter().map(|v| *v * *v).sum::<T>().sqrt();
    let mut out = vec![T::default(); nodes * nodes];
    for a in 0..nodes {
        let row_a = &words[a * dim..(a + 1) * dim];
        for b in 0..nodes {
            let row_b = &words[b * dim..(b + 1) * dim];
            let denominator = norm(row_a) * norm(row_b);
            if denominator > T::default() {
                let dot: T = row_a.iter().zip(row_b).map(|(x, y)| *x * *y).sum();
                out[a * nodes + b] = dot / denominator;
            }
        }
    }
    out
}

fn dot_of<T: Real>(a: &[T], b: &[T]) -> T {
    a.iter().zip(b).map(|(x, y)| *x * *y).sum()
}

/// The input side of one product `X W` (`X`: `[rows, in_dim]`) being differentiated.
#[derive(Clone, Copy)]
struct ProductGradient<'a, T> {
    input: &'a [T],
    rows: usize,
    in_dim: usize,
    out_dim: usize,
}

impl TargetGraphBranch {
    /// `Â (X W) + b` (plus `X W_self` with a self weight), then ReLU, into `increment`
    /// (`[N, B, G]`); `product` is scratch.
    #[allow(clippy::too_many_arguments)]
    fn layer_forward<T: Real>(
        &self,
        model: &Model<T>,
        layer: usize,
        params: &[T],
        input: &[T],
        batch: usize,
        product: &mut [T],
        increment: &mut [T],
    ) {
        let (dense, self_weight) = (&self.layers[layer], self.self_weight(layer));
        let nodes = model.dims.num_nodes;
        let (rows, g) = (nodes * batch, dense.out_dim);
        matmul(
            mat_mut(product, rows, g),
            Accum::Replace,
            mat(input, rows, dense.in_dim),
            mat(&params[dense.weight.clone()], dense.in_dim, g),
            T::from_f64(1.0),
            model.par(rows * dense.in_dim * g),
        );
        model.adjacency_times(
            Transpose::No,
            &product[..rows * g],
            batch * g,
            &mut increment[..rows * g],
        );
        if let Some(self_weight) = self_weight {
            matmul(
                mat_mut(increment, rows, g),
                Accum::Add,
                mat(input, rows, dense.in_dim),
                mat(&params[self_weight.clone()], dense.in_dim, g),
                T::from_f64(1.0),
                model.par(rows * dense.in_dim * g),
            );
        }
        let bias = &params[dense.bias.clone()];
        for row in increment[..rows * g].chunks_exact_mut(g) {
            for (value, &offset) in row.iter_mut().zip(bias) {
                *value = (*value + offset).relu();
            }
        }
    }

    /// `Xw = ReLU(FC_w(word table))`, recomputed in every call.
    fn node_word_forward<T: Real>(&self, call: BranchCall<'_, T>, work: &mut TargetGraphWork<T>) {
        let (model, nodes) = (call.model, call.model.dims.num_nodes);
        self.node_word.forward(
            model.par(nodes * model.dims.word_dim * self.word_embed),
            call.params,
            RowMajor::new(&model.node_words, nodes, model.dims.word_dim),
            RowMajorMut::new(&mut work.node_embed, nodes, self.word_embed),
        );
    }

    /// Layer 1's input `x0 = [r, Xw]` and the flag and cosine columns of every layer's
    /// buffer.
    fn node_inputs<T: Real>(&self, call: BranchCall<'_, T>, work: &mut TargetGraphWork<T>) {
        let (model, inputs) = (call.model, call.inputs);
        let (batch, nodes) = (inputs.batch, model.dims.num_nodes);
        let detectors = model.dims.scores_len;
        let readings = model.dims.detections_len();
        let (g, w) = (self.hidden, self.word_embed);
        let zero = T::default();
        let one = T::from_f64(1.0);
        let in0 = self.layer_in(0);
        let stride = g + TARGET_FEATURES;
        for node in 0..nodes {
            for (sample, &target) in inputs.targets.iter().enumerate() {
                let target = target as usize;
                let reading = &inputs.scores[sample * readings..(sample + 1) * readings];
                let flag = if node == target { one } else { zero };
                let cosine = model.word_cosines[node * nodes + target];
                let row = &mut work.x0[(node * batch + sample) * in0..][..in0];
                match model.node_detectors[node] {
                    Some(d) => {
                        row[0] = reading[d];
                        row[1] = one;
                        row[2] = reading[detectors + d];
                        row[3] = reading[2 * detectors + d];
                        row[4] = reading[3 * detectors + d];
                    }
                    None => {
                        row[..4].fill(zero);
                        row[4] = one;
                    }
                }
                row[5] = flag;
                row[6] = cosine;
                row[NODE_EVIDENCE..].copy_from_slice(&work.node_embed[node * w..(node + 1) * w]);
                for h in &mut work.h {
                    let at = (node * batch + sample) * stride + g;
                    h[at] = flag;
                    h[at + 1] = cosine;
                }
            }
        }
    }

    /// The layers: `h1 = ReLU(...)`, `h_l = h_{l-1} + ReLU(...)`.
    fn layers_forward<T: Real>(&self, call: BranchCall<'_, T>, work: &mut TargetGraphWork<T>) {
        let (batch, nodes) = (call.inputs.batch, call.model.dims.num_nodes);
        let g = self.hidden;
        let stride = g + TARGET_FEATURES;
        for layer in 0..LAYERS {
            let (done, rest) = work.h.split_at_mut(layer);
            let input: &[T] = if layer == 0 {
                &work.x0
            } else {
                &done[layer - 1]
            };
            self.layer_forward(
                call.model,
                layer,
                call.params,
                input,
                batch,
                &mut work.product,
                &mut work.increment[layer],
            );
            let out = &mut rest[0];
            for row in 0..nodes * batch {
                let increment = &work.increment[layer][row * g..(row + 1) * g];
                let out_row = &mut out[row * stride..row * stride + g];
                if layer == 0 {
                    out_row.copy_from_slice(increment);
                } else {
                    let previous = &done[layer - 1][row * stride..row * stride + g];
                    for ((value, &base), &step) in out_row.iter_mut().zip(previous).zip(increment) {
                        *value = base + step;
                    }
                }
            }
        }
    }

    /// Readout: the target node's features, attention pooling keyed on them, the max
    /// over nodes, and `FC([t, a, m] -> E)` into `output`.
    fn readout_forward<T: Real>(
        &self,
        call: BranchCall<'_, T>,
        work: &mut TargetGraphWork<T>,
        output: RowMajorMut<'_, T>,
    ) {
        let BranchCall {
            model,
            params,
            inputs,
        } = call;
        let (batch, nodes) = (inputs.batch, model.dims.num_nodes);
        let g = self.hidden;
        let stride = g + TARGET_FEATURES;
        let zero = T::default();
        let last = &work.h[LAYERS - 1];
        let node_row = |node: usize, sample: usize| {
            let at = (node * batch + sample) * stride;
            &last[at..at + g]
        };
        for (sample, &target) in inputs.targets.iter().enumerate() {
            work.target_feat[sample * g..(sample + 1) * g]
                .copy_from_slice(node_row(target as usize, sample));
        }
        self.query.forward(
            Par::Seq,
            params,
            RowMajor::new(&work.target_feat, batch, g),
            RowMajorMut::new(&mut work.query, batch, g),
        );
        let scale = T::from_f64(1.0 / (g as f64).sqrt());
        for sample in 0..batch {
            let query = &work.query[sample * g..(sample + 1) * g];
            let logits = &mut work.attention[sample * nodes..(sample + 1) * nodes];
            for (node, logit) in logits.iter_mut().enumerate() {
                *logit = dot_of(node_row(node, sample), query) * scale;
            }
            let max = logits
                .iter()
                .copied()
                .fold(logits[0], |a, b| if b > a { b } else { a });
            let mut total = zero;
            for logit in logits.iter_mut() {
                *logit = (*logit - max).exp();
                total += *logit;
            }
            for logit in logits.iter_mut() {
                *logit /= total;
            }
            let readout = &mut work.readout_in[sample * 3 * g..(sample + 1) * 3 * g];
            readout[..g].copy_from_slice(&work.target_feat[sample * g..(sample + 1) * g]);
            let (pooled, maxed) = readout[g..].split_at_mut(g);
            pooled.fill(zero);
            maxed.copy_from_slice(node_row(0, sample));
            let argmax = &mut work.argmax[sample * g..(sample + 1) * g];
            argmax.fill(0);
            for node in 0..nodes {
                let alpha = work.attention[sample * nodes + node];
                for (j, &value) in node_row(node, sample).iter().enumerate() {
                    pooled[j] += alpha * value;
                    if value > maxed[j] {
                        maxed[j] = value;
                        argmax[j] = node;
                    }
                }
            }
        }
        self.readout.forward(
            model.par(batch * 3 * g * self.readout.out_dim),
            params,
            RowMajor::new(&work.readout_in, batch, 3 * g),
            output,
        );
    }

    /// Backward of the readout FC: `d_readout_in = dL/d[t, a, m]`.
    fn readout_backward<T: Real>(
        &self,
        call: BranchCall<'_, T>,
        work: &mut TargetGraphWork<T>,
        (output, d_output): (RowMajor<'_, T>, RowMajorMut<'_, T>),
        grads: &mut [T],
    ) {
        let (batch, g) = (call.inputs.batch, self.hidden);
        self.readout.backward(
            call.model.par(batch * 3 * g * self.readout.out_dim),
            call.params,
            (RowMajor::new(&work.readout_in, batch, 3 * g), output),
            d_output,
            grads,
            Some((
                RowMajorMut::new(&mut work.d_readout_in, batch, 3 * g),
                Accum::Replace,
            )),
        );
    }

    /// dL/dh3 from the attention pooling and the max (into `d_h`), dL/dq from the
    /// attention (into `d_query`), and dL/dt from the readout (into `d_target_feat`).
    fn pooling_backward<T: Real>(&self, nodes: usize, batch: usize, work: &mut TargetGraphWork<T>) {
        let g = self.hidden;
        let stride = g + TARGET_FEATURES;
        let zero = T::default();
        let scale = T::from_f64(1.0 / (g as f64).sqrt());
        let last = &work.h[LAYERS - 1];
        work.d_h.fill(zero);
        for sample in 0..batch {
            let d_readout = &work.d_readout_in[sample * 3 * g..(sample + 1) * 3 * g];
            let (d_target, rest) = d_readout.split_at(g);
            let (d_pooled, d_max) = rest.split_at(g);
            work.d_target_feat[sample * g..(sample + 1) * g].copy_from_slice(d_target);
            let alphas = &work.attention[sample * nodes..(sample + 1) * nodes];
            let query = &work.query[sample * g..(sample + 1) * g];
            // dα_n = h_n · da; de_n = α_n (dα_n - Σ_k α_k dα_k).
            let d_alpha = &mut work.d_attention[sample * nodes..(sample + 1) * nodes];
            let mut weighted = zero;
            for (node, d) in d_alpha.iter_mut().enumerate() {
                let at = (node * batch + sample) * stride;
                *d = dot_of(&last[at..at + g], d_pooled);
                weighted += alphas[node] * *d;
            }
            let d_query = &mut work.d_query[sample * g..(sample + 1) * g];
            d_query.fill(zero);
            for node in 0..nodes {
                let at = (node * batch + sample) * stride;
                let h_row = &last[at..at + g];
                let de = alphas[node] * (d_alpha[node] - weighted) * scale;
                let d_row = &mut work.d_h[(node * batch + sample) * g..][..g];
                for j in 0..g {
                    d_row[j] += alphas[node] * d_pooled[j] + de * query[j];
                    d_query[j] += de * h_row[j];
                }
            }
            let argmax = &work.argmax[sample * g..(sample + 1) * g];
            for (j, &node) in argmax.iter().enumerate() {
                work.d_h[(node * batch + sample) * g + j] += d_max[j];
            }
        }
    }

    /// The query's backward adds into dt; then dt goes to the target node's row of
    /// `d_h`.
    fn query_backward<T: Real>(
        &self,
        call: BranchCall<'_, T>,
        work: &mut TargetGraphWork<T>,
        grads: &mut [T],
    ) {
        let (batch, g) = (call.inputs.batch, self.hidden);
        self.query.backward(
            Par::Seq,
            call.params,
            (
                RowMajor::new(&work.target_feat, batch, g),
                RowMajor::new(&[], 0, g),
            ),
            RowMajorMut::new(&mut work.d_query, batch, g),
            grads,
            Some((
                RowMajorMut::new(&mut work.d_target_feat, batch, g),
                Accum::Add,
            )),
        );
        for (sample, &target) in call.inputs.targets.iter().enumerate() {
            let d_row = &mut work.d_h[(target as usize * batch + sample) * g..][..g];
            for (d, &dt) in d_row.iter_mut().zip(&work.d_target_feat[sample * g..]) {
                *d += dt;
            }
        }
    }

    /// Backward of layer `layer`: on entry `d_h` holds dL/dh_l; on return, for
    /// `layer > 0`, dL/dh_{l-1}, and `d_input` dL/d(layer input) (for layer 1, the
    /// word embedding's part of it).
    fn layer_backward<T: Real>(
        &self,
        call: BranchCall<'_, T>,
        layer: usize,
        work: &mut TargetGraphWork<T>,
        grads: &mut [T],
    ) {
        let (model, params) = (call.model, call.params);
        let (batch, g) = (call.inputs.batch, self.hidden);
        let rows = model.dims.num_nodes * batch;
        let zero = T::default();
        let dense = &self.layers[layer];
        let in_dim = dense.in_dim;
        // d_pre = dh_l masked by the ReLU of the increment.
        let increment = &work.increment[layer];
        for ((d_pre, &d_h), &value) in work.d_pre[..rows * g]
            .iter_mut()
            .zip(&work.d_h[..rows * g])
            .zip(&increment[..rows * g])
        {
            *d_pre = if value > zero { d_h } else { zero };
        }
        let d_bias = &mut grads[dense.bias.clone()];
        for row in work.d_pre[..rows * g].chunks_exact(g) {
            for (total, &d) in d_bias.iter_mut().zip(row) {
                *total += d;
            }
        }
        // dM = Âᵀ d_pre, the gradient of X W, into `product`.
        model.adjacency_times(
            Transpose::Yes,
            &work.d_pre[..rows * g],
            batch * g,
            &mut work.product[..rows * g],
        );
        let input: &[T] = if layer == 0 {
            &work.x0
        } else {
            &work.h[layer - 1]
        };
        let product = ProductGradient {
            input,
            rows,
            in_dim,
            out_dim: g,
        };
        product_backward(
            model,
            product,
            &work.product,
            (
                &params[dense.weight.clone()],
                &mut grads[dense.weight.clone()],
            ),
            &mut work.d_input,
            Accum::Replace,
        );
        // The self path: d_pre is the gradient of X W_self itself.
        if let Some(self_weight) = self.self_weight(layer) {
            product_backward(
                model,
                product,
                &work.d_pre,
                (
                    &params[self_weight.clone()],
                    &mut grads[self_weight.clone()],
                ),
                &mut work.d_input,
                Accum::Add,
            );
        }
        if layer > 0 {
            // h_l = h_{l-1} + increment: dh_{l-1} = dh_l (already in d_h) + dX[:, :G]
            // (the flag and cosine columns are data).
            for row in 0..rows {
                let d_x = &work.d_input[row * in_dim..row * in_dim + g];
                let d_row = &mut work.d_h[row * g..(row + 1) * g];
                for (d, &dx) in d_row.iter_mut().zip(d_x) {
                    *d += dx;
                }
            }
        }
    }

    /// `dXw[n] = Σ_b dX0[n, b, NODE_EVIDENCE..]`, then FC_w's backward.
    fn node_word_backward<T: Real>(
        &self,
        call: BranchCall<'_, T>,
        work: &mut TargetGraphWork<T>,
        grads: &mut [T],
    ) {
        let model = call.model;
        let (batch, nodes) = (call.inputs.batch, model.dims.num_nodes);
        let (w, in0) = (self.word_embed, self.layer_in(0));
        work.d_node_embed.fill(T::default());
        for node in 0..nodes {
            let d_row = &mut work.d_node_embed[node * w..(node + 1) * w];
            for sample in 0..batch {
                let d_x = &work.d_input[(node * batch + sample) * in0..][..in0];
                for (d, &dx) in d_row.iter_mut().zip(&d_x[NODE_EVIDENCE..]) {
                    *d += dx;
                }
            }
        }
        self.node_word.backward(
            model.par(nodes * model.dims.word_dim * w),
            call.params,
            (
                RowMajor::new(&model.node_words, nodes, model.dims.word_dim),
                RowMajor::new(&work.node_embed, nodes, w),
            ),
            RowMajorMut::new(&mut work.d_node_embed, nodes, w),
            grads,
            None,
        );
    }
}

/// Backward of `X W` given `d_product = dL/d(X W)`: `dW += Xᵀ d_product` and
/// `dX (accum)= d_product Wᵀ`.
fn product_backward<T: Real>(
    model: &Model<T>,
    product: ProductGradient<'_, T>,
    d_product: &[T],
    (weight, d_weight): (&[T], &mut [T]),
    d_input: &mut [T],
    input_accum: Accum,
) {
    let ProductGradient {
        input,
        rows,
        in_dim,
        out_dim,
    } = product;
    let one = T::from_f64(1.0);
    let par = model.par(rows * in_dim * out_dim);
    matmul(
        mat_mut(d_weight, in_dim, out_dim),
        Accum::Add,
        mat(input, rows, in_dim).transpose(),
        mat(d_product, rows, out_dim),
        one,
        par,
    );
    matmul(
        mat_mut(d_input, rows, in_dim),
        input_accum,
        mat(d_product, rows, out_dim),
        mat(weight, in_dim, out_dim).transpose(),
        one,
        par,
    );
}

impl<T: Real> Branch<T> for TargetGraphBranch {
    fn joint_width(&self) -> usize {
        self.readout.out_dim
    }

    fn constants_read(&self) -> ConstantsRead {
        ConstantsRead {
            adjacency: true,
            node_detectors: true,
        }
    }

    fn nonzero_widths(&self) -> Vec<(&'static str, usize)> {
        vec![("node_hidden", self.hidden)]
    }

    fn prepare(&self, model: &Model<T>, work: &mut BranchWork, batch: usize) {
        work.get_mut::<TargetGraphWork<T>>()
            .prepare(self, model.dims.num_nodes, batch);
    }

    /// Ignores the weights promise: everything, the node word embedding included, is
    /// recomputed in every call.
    fn forward(
        &self,
        call: BranchCall<'_, T>,
        _weights: Option<WeightsKey>,
        work: &mut BranchWork,
        output: RowMajorMut<'_, T>,
    ) {
        let work = work.get_mut::<TargetGraphWork<T>>();
        self.node_word_forward(call, work);
        self.node_inputs(call, work);
        self.layers_forward(call, work);
        self.readout_forward(call, work, output);
    }

    fn backward(
        &self,
        call: BranchCall<'_, T>,
        work: &mut BranchWork,
        output: (RowMajor<'_, T>, RowMajorMut<'_, T>),
        grads: &mut [T],
    ) {
        let work = work.get_mut::<TargetGraphWork<T>>();
        self.readout_backward(call, work, output, grads);
        self.pooling_backward(call.model.dims.num_nodes, call.inputs.batch, work);
        self.query_backward(call, work, grads);
        for layer in (0..LAYERS).rev() {
            self.layer_backward(call, layer, work, grads);
        }
        self.node_word_backward(call, work, grads);
    }

    fn store_step(&self, gathered: &mut BranchWork, step: &BranchWork, rows: NodeRows) -> bool {
        let Some(step) = step.get::<TargetGraphWork<T>>() else {
            return false;
        };
        gathered
            .get_mut::<TargetGraphWork<T>>()
            .store_step(step, self, rows);
        true
    }

    fn flops_per_frame(&self, dims: &ModelDims) -> (u64, u64) {
        let fc = |inputs: usize, outputs: usize| 2 * (inputs * outputs) as u64;
        let (nodes, g) = (dims.num_nodes, self.hidden);
        let propagate = fc(nodes * nodes, g);
        // X W, and X W_self beside it when the node's own features have their path.
        let products = match self.update {
            NodeUpdate::Mixed => 1,
            NodeUpdate::SelfAndNeighbours => 2,
        };
        let layer1 = products * fc(nodes * (NODE_EVIDENCE + self.word_embed), g) + propagate;
        let layers = 2 * (products * fc(nodes * (g + 2), g) + propagate);
        // The query, the attention logits and pooling (2 N G), the readout.
        let readout = fc(g, g) + 2 * fc(nodes, g) + fc(3 * g, self.readout.out_dim);
        let forward = layer1 + layers + readout;
        (forward, 2 * forward)
    }

    fn flops_per_call(&self, dims: &ModelDims) -> (u64, u64) {
        let node_word = 2 * (dims.num_nodes * dims.word_dim * self.word_embed) as u64;
        (node_word, node_word)
    }

    fn clone_box(&self) -> Box<dyn Branch<T>> {
        Box::new(self.clone())
    }
}
