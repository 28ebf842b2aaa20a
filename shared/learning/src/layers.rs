//! The model's building blocks, each with a forward pass and a hand-written backward
//! pass over faer matrix products.
//!
//! - [`Dense`]: `y = act(x W + b)` on row-major `[B, in]` activations.
//! - [`GraphConv`]: a Kipf GCN layer `Z = act(Â H W)` on node-major `[N, B, F]`
//!   activations (all samples of a batch at once: `H W` is one GEMM over `N * B` rows,
//!   and `Â (H W)` is one GEMM over `B * F` columns).
//! - [`GraphInputConv`]: the first GCN layer, specialised to its input structure.
//!   Node `n`'s input is `[s_b, w_n]`: the score embedding `s_b` (identical for every
//!   node) next to the node's word embedding `w_n` (independent of the observation). With
//!   `W = [W_top; W_bottom]` this gives the exact identity
//!   `Â X W = (Â 1) (s_b W_top) + Â (Xw W_bottom)`: per sample a rank-1 term plus an
//!   `[N, G]` matrix shared by the whole batch, instead of an `[N, 2E] x [2E, G]`
//!   product per sample.
//!
//! Backward conventions (the same for every layer): the caller passes the forward's
//! inputs and outputs again, `d_output` holds dL/d(output) on entry and is overwritten
//! with dL/d(pre-activation), parameter gradients are *accumulated* into `grads` (a
//! buffer with the parameter layout), and input gradients are *written* (replaced).

use std::ops::Range;

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

use crate::params::{ParamInit, ParamLayout};
use crate::scalar::Real;

/// The nonlinearity after a layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// No nonlinearity (heads, the last GCN layer).
    Identity,
    /// max(x, 0).
    Relu,
}

impl Activation {
    #[inline(always)]
    fn apply<T: Real>(self, value: T) -> T {
        match self {
            Activation::Identity => value,
            Activation::Relu => value.relu(),
        }
    }

    /// Turns dL/d(output) into dL/d(pre-activation), given the outputs.
    fn mask_in_place<T: Real>(self, d_output: &mut [T], output: &[T]) {
        if self == Activation::Relu {
            let zero = T::default();
            for (gradient, &value) in d_output.iter_mut().zip(output) {
                if value <= zero {
                    *gradient = zero;
                }
            }
        }
    }
}

#[inline(always)]
fn one<T: Real>() -> T {
    T::from_f64(1.0)
}

/// A read-only row-major matrix view with a row stride: a whole buffer, or a block of
/// columns inside a wider buffer (how concatenated features are addressed without
/// copying).
#[derive(Clone, Copy, Debug)]
pub struct RowMajor<'a, T> {
    data: &'a [T],
    rows: usize,
    cols: usize,
    stride: usize,
}

impl<'a, T: Real> RowMajor<'a, T> {
    /// The whole of `data` as `[rows, cols]`; `data.len()` must be `rows * cols`.
    pub fn new(data: &'a [T], rows: usize, cols: usize) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "RowMajor::new: length is not rows * cols"
        );
        Self {
            data,
            rows,
            cols,
            stride: cols,
        }
    }

    /// Columns `first_col..first_col + cols` of `data` viewed as `[rows, stride]`.
    pub fn columns(
        data: &'a [T],
        rows: usize,
        stride: usize,
        first_col: usize,
        cols: usize,
    ) -> Self {
        assert!(first_col + cols <= stride && data.len() >= rows * stride);
        let data = if rows == 0 {
            &data[..0]
        } else {
            &data[first_col..(rows - 1) * stride + first_col + cols]
        };
        Self {
            data,
            rows,
            cols,
            stride,
        }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Row `index` as a contiguous slice of `cols` values.
    #[inline]
    pub fn row(&self, index: usize) -> &'a [T] {
        let start = index * self.stride;
        &self.data[start..start + self.cols]
    }

    /// The faer view.
    pub fn mat(&self) -> MatRef<'a, T> {
        MatRef::from_row_major_slice_with_stride(self.data, self.rows, self.cols, self.stride)
    }
}

/// A mutable row-major matrix view with a row stride (see [`RowMajor`]).
#[derive(Debug)]
pub struct RowMajorMut<'a, T> {
    data: &'a mut [T],
    rows: usize,
    cols: usize,
    stride: usize,
}

impl<'a, T: Real> RowMajorMut<'a, T> {
    /// The whole of `data` as `[rows, cols]`; `data.len()` must be `rows * cols`.
    pub fn new(data: &'a mut [T], rows: usize, cols: usize) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "RowMajorMut::new: length is not rows * cols"
        );
        Self {
            data,
            rows,
            cols,
            stride: cols,
        }
    }

    /// Columns `first_col..first_col + cols` of `data` viewed as `[rows, stride]`.
    pub fn columns(
        data: &'a mut [T],
        rows: usize,
        stride: usize,
        first_col: usize,
        cols: usize,
    ) -> Self {
        assert!(first_col + cols <= stride && data.len() >= rows * stride);
        let data = if rows == 0 {
            &mut data[..0]
        } else {
            &mut data[first_col..(rows - 1) * stride + first_col + cols]
        };
        Self {
            data,
            rows,
            cols,
            stride,
        }
    }

    /// Row `index`, mutable.
    #[inline]
    pub fn row_mut(&mut self, index: usize) -> &mut [T] {
        let start = index * self.stride;
        &mut self.data[start..start + self.cols]
    }

    /// A read-only view of the same block.
    pub fn rb(&self) -> RowMajor<'_, T> {
        RowMajor {
            data: self.data,
            rows: self.rows,
            cols: self.cols,
            stride: self.stride,
        }
    }

    /// The faer view.
    ///
    /// Built as the transpose of a column-major view on purpose: faer 0.24.4's
    /// `MatMut::from_row_major_slice_with_stride_mut` passes its strides swapped
    /// (`(1, row_stride)`, i.e. column-major), which computes wrong products and writes
    /// outside the slice. The read-only `MatRef` constructor is correct.
    pub fn mat_mut(&mut self) -> MatMut<'_, T> {
        MatMut::from_column_major_slice_with_stride_mut(
            self.data,
            self.cols,
            self.rows,
            self.stride,
        )
        .transpose_mut()
    }
}

/// A fully connected layer `y = act(x W + b)`, `W: [in, out]`, `b: [out]`, whose
/// parameters live at fixed ranges of the flat buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    /// Input width.
    pub in_dim: usize,
    /// Output width.
    pub out_dim: usize,
    /// Nonlinearity applied to the output.
    pub activation: Activation,
    /// Range of `W` (`[in, out]`, row-major) in the flat buffer.
    pub weight: Range<usize>,
    /// Range of `b` (`[out]`) in the flat buffer.
    pub bias: Range<usize>,
}

impl Dense {
    /// Declares `{name}.weight` and `{name}.bias` in `layout`.
    pub fn declare(
        layout: &mut ParamLayout,
        name: &str,
        (in_dim, out_dim): (usize, usize),
        activation: Activation,
        weight_init: ParamInit,
    ) -> Self {
        let weight = layout.push(&format!("{name}.weight"), &[in_dim, out_dim], weight_init);
        let bias = layout.push(&format!("{name}.bias"), &[out_dim], ParamInit::Zeros);
        Self {
            in_dim,
            out_dim,
            activation,
            weight,
            bias,
        }
    }

    /// FLOPs of the forward pass per input row (2 per multiply-add).
    pub fn forward_flops(&self) -> u64 {
        2 * (self.in_dim * self.out_dim) as u64
    }

    fn weight_mat<'a, T: Real>(&self, params: &'a [T]) -> MatRef<'a, T> {
        MatRef::from_row_major_slice(&params[self.weight.clone()], self.in_dim, self.out_dim)
    }

    /// `output [B, out] = act(input [B, in] W + b)`.
    pub fn forward<T: Real>(
        &self,
        par: Par,
        params: &[T],
        input: RowMajor<'_, T>,
        mut output: RowMajorMut<'_, T>,
    ) {
        debug_assert_eq!(input.cols(), self.in_dim);
        matmul(
            output.mat_mut(),
            Accum::Replace,
            input.mat(),
            self.weight_mat(params),
            one::<T>(),
            par,
        );
        let bias = &params[self.bias.clone()];
        for row in 0..input.rows() {
            for (value, &offset) in output.row_mut(row).iter_mut().zip(bias) {
                *value = self.activation.apply(*value + offset);
            }
        }
    }

    /// Backward of [`Dense::forward`] (see the module's conventions). `output` is read
    /// only by ReLU layers; an identity layer may be given an empty view. `d_input`, when
    /// given, receives dL/d(input) `[B, in]`: written with `Accum::Replace`, added with
    /// `Accum::Add` (for an input that feeds several layers, like the hidden layer
    /// feeding both heads).
    pub fn backward<T: Real>(
        &self,
        par: Par,
        params: &[T],
        (input, output): (RowMajor<'_, T>, RowMajor<'_, T>),
        mut d_output: RowMajorMut<'_, T>,
        grads: &mut [T],
        d_input: Option<(RowMajorMut<'_, T>, Accum)>,
    ) {
        let rows = input.rows();
        if self.activation != Activation::Identity {
            for row in 0..rows {
                self.activation
                    .mask_in_place(d_output.row_mut(row), output.row(row));
            }
        }
        let d_bias = &mut grads[self.bias.clone()];
        for row in 0..rows {
            for (total, &gradient) in d_bias.iter_mut().zip(d_output.rb().row(row)) {
                *total += gradient;
            }
        }
        // dW [in, out] += x^T [in, B] dY [B, out]
        let d_weight = MatMut::from_row_major_slice_mut(
            &mut grads[self.weight.clone()],
            self.in_dim,
            self.out_dim,
        );
        matmul(
            d_weight,
            Accum::Add,
            input.mat().transpose(),
            d_output.rb().mat(),
            one::<T>(),
            par,
        );
        // dX [B, in] = dY [B, out] W^T [out, in]
        if let Some((mut d_input, accum)) = d_input {
            matmul(
                d_input.mat_mut(),
                accum,
                d_output.rb().mat(),
                self.weight_mat(params).transpose(),
                one::<T>(),
                par,
            );
        }
    }
}

/// The normalised adjacency of the knowledge graph, as the GCN layers consume it.
#[derive(Clone, Copy, Debug)]
pub struct Graph<'a, T> {
    /// Â = D^-1/2 (A + I) D^-1/2, `[N, N]` row-major.
    pub adj_norm: &'a [T],
    /// Â 1: the row sums of Â, `[N]`.
    pub adj_row_sums: &'a [T],
    /// N, the number of nodes.
    pub nodes: usize,
}

impl<'a, T: Real> Graph<'a, T> {
    fn adj(&self) -> MatRef<'a, T> {
        MatRef::from_row_major_slice(self.adj_norm, self.nodes, self.nodes)
    }
}

/// Node-major activations of a whole batch: `[N, B, features]` row-major.
#[derive(Clone, Copy, Debug)]
pub struct NodeMajor<'a, T> {
    /// The values, `N * batch * features` of them.
    pub data: &'a [T],
    /// B.
    pub batch: usize,
    /// Features per node and sample.
    pub features: usize,
}

/// A Kipf graph convolution `Z = act(Â H W)`, `W: [in, out]`, no bias (the paper's
/// formula), on node-major activations.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphConv {
    /// Input features per node.
    pub in_dim: usize,
    /// Output features per node.
    pub out_dim: usize,
    /// Nonlinearity applied to the output.
    pub activation: Activation,
    /// Range of `W` (`[in, out]`) in the flat buffer.
    pub weight: Range<usize>,
}

/// Buffers the backward pass of a [`GraphConv`] works in.
#[derive(Debug)]
pub struct GraphConvGrads<'a, T> {
    /// dL/d(output) `[N, B, out]` on entry; overwritten with dL/d(pre-activation).
    pub d_output: &'a mut [T],
    /// Scratch `[N, B, out]` (receives dL/d(H W)); the forward's `product` buffer can
    /// be reused.
    pub scratch: &'a mut [T],
    /// Parameter gradients (accumulated), flat layout.
    pub grads: &'a mut [T],
    /// When given, receives dL/dH `[N, B, in]`.
    pub d_input: Option<&'a mut [T]>,
}

impl GraphConv {
    /// Declares `{name}.weight` in `layout`.
    pub fn declare(
        layout: &mut ParamLayout,
        name: &str,
        (in_dim, out_dim): (usize, usize),
        activation: Activation,
        weight_init: ParamInit,
    ) -> Self {
        let weight = layout.push(&format!("{name}.weight"), &[in_dim, out_dim], weight_init);
        Self {
            in_dim,
            out_dim,
            activation,
            weight,
        }
    }

    /// FLOPs of the forward pass per sample on `nodes` nodes.
    pub fn forward_flops(&self, nodes: usize) -> u64 {
        2 * (nodes * self.in_dim * self.out_dim + nodes * nodes * self.out_dim) as u64
    }

    fn weight_mat<'a, T: Real>(&self, params: &'a [T]) -> MatRef<'a, T> {
        MatRef::from_row_major_slice(&params[self.weight.clone()], self.in_dim, self.out_dim)
    }

    /// `output [N, B, out] = act(Â (input [N*B, in] W))`; `product` `[N, B, out]` is
    /// scratch for `H W`.
    pub fn forward<T: Real>(
        &self,
        par: Par,
        params: &[T],
        graph: Graph<'_, T>,
        input: NodeMajor<'_, T>,
        product: &mut [T],
        output: &mut [T],
    ) {
        let rows = graph.nodes * input.batch;
        debug_assert_eq!(input.features, self.in_dim);
        // M [N*B, out] = H [N*B, in] W [in, out]
        let input_mat = MatRef::from_row_major_slice(input.data, rows, self.in_dim);
        matmul(
            MatMut::from_row_major_slice_mut(product, rows, self.out_dim),
            Accum::Replace,
            input_mat,
            self.weight_mat(params),
            one::<T>(),
            par,
        );
        // Z [N, B*out] = Â [N, N] M [N, B*out]
        let wide = input.batch * self.out_dim;
        matmul(
            MatMut::from_row_major_slice_mut(output, graph.nodes, wide),
            Accum::Replace,
            graph.adj(),
            MatRef::from_row_major_slice(product, graph.nodes, wide),
            one::<T>(),
            par,
        );
        for value in output.iter_mut() {
            *value = self.activation.apply(*value);
        }
    }

    /// Backward of [`GraphConv::forward`], given its `input` and `output`.
    pub fn backward<T: Real>(
        &self,
        par: Par,
        params: &[T],
        graph: Graph<'_, T>,
        (input, output): (NodeMajor<'_, T>, &[T]),
        buffers: GraphConvGrads<'_, T>,
    ) {
        let GraphConvGrads {
            d_output,
            scratch,
            grads,
            d_input,
        } = buffers;
        let rows = graph.nodes * input.batch;
        let wide = input.batch * self.out_dim;
        self.activation.mask_in_place(d_output, output);
        // dM [N, B*out] = Â^T dZ
        matmul(
            MatMut::from_row_major_slice_mut(scratch, graph.nodes, wide),
            Accum::Replace,
            graph.adj().transpose(),
            MatRef::from_row_major_slice(d_output, graph.nodes, wide),
            one::<T>(),
            par,
        );
        let d_product = MatRef::from_row_major_slice(scratch, rows, self.out_dim);
        // dW [in, out] += H^T [in, N*B] dM [N*B, out]
        matmul(
            MatMut::from_row_major_slice_mut(
                &mut grads[self.weight.clone()],
                self.in_dim,
                self.out_dim,
            ),
            Accum::Add,
            MatRef::from_row_major_slice(input.data, rows, self.in_dim).transpose(),
            d_product,
            one::<T>(),
            par,
        );
        // dH [N*B, in] = dM [N*B, out] W^T
        if let Some(d_input) = d_input {
            matmul(
                MatMut::from_row_major_slice_mut(d_input, rows, self.in_dim),
                Accum::Replace,
                d_product,
                self.weight_mat(params).transpose(),
                one::<T>(),
                par,
            );
        }
    }
}

/// The first GCN layer `H1 = ReLU(Â X W)`, `W: [2E, G]`, with node inputs
/// `X[n] = [s_b, w_n]` (see the module doc for the exact factorisation it uses).
#[derive(Clone, Debug, PartialEq)]
pub struct GraphInputConv {
    /// E, the width of each half of a node's input.
    pub embed: usize,
    /// G, output features per node.
    pub out_dim: usize,
    /// Range of `W` (`[2E, G]`; rows `0..E` act on `s_b`, rows `E..2E` on `w_n`).
    pub weight: Range<usize>,
}

/// The observation-dependent and the node-dependent inputs of a [`GraphInputConv`].
#[derive(Clone, Copy, Debug)]
pub struct GraphInputs<'a, T> {
    /// B.
    pub batch: usize,
    /// s: the score embeddings, `[B, E]`.
    pub score_embed: &'a [T],
    /// Xw: the node word embeddings, `[N, E]`.
    pub node_embed: &'a [T],
}

/// Scratch of a [`GraphInputConv`]; the backward pass reuses the forward's buffers.
#[derive(Debug)]
pub struct GraphInputScratch<'a, T> {
    /// `s W_top` `[B, G]` (forward) / its gradient (backward).
    pub score_proj: &'a mut [T],
    /// `Xw W_bottom` `[N, G]` (forward) / its gradient (backward).
    pub node_proj: &'a mut [T],
    /// `Â Xw W_bottom` `[N, G]` (forward) / its gradient (backward).
    pub node_term: &'a mut [T],
}

/// Gradient outputs of [`GraphInputConv::backward`].
#[derive(Debug)]
pub struct GraphInputGrads<'a, T> {
    /// dL/d(output) `[N, B, G]` on entry; overwritten with dL/d(pre-activation).
    pub d_output: &'a mut [T],
    /// Parameter gradients (accumulated), flat layout.
    pub grads: &'a mut [T],
    /// Receives dL/ds `[B, E]`.
    pub d_score_embed: &'a mut [T],
    /// Receives dL/dXw `[N, E]`.
    pub d_node_embed: &'a mut [T],
}

impl GraphInputConv {
    /// Declares `{name}.weight` (`[2E, G]`) in `layout`.
    pub fn declare(layout: &mut ParamLayout, name: &str, embed: usize, out_dim: usize) -> Self {
        let weight = layout.push(
            &format!("{name}.weight"),
            &[2 * embed, out_dim],
            ParamInit::HeUniform,
        );
        Self {
            embed,
            out_dim,
            weight,
        }
    }

    /// FLOPs per sample of the forward pass (the rank-1 term and the sum).
    pub fn forward_flops_per_sample(&self, nodes: usize) -> u64 {
        2 * (self.embed * self.out_dim + nodes * self.out_dim) as u64
    }

    /// FLOPs per call shared by the whole batch (`Â (Xw W_bottom)`).
    pub fn forward_flops_per_call(&self, nodes: usize) -> u64 {
        2 * (nodes * self.embed * self.out_dim + nodes * nodes * self.out_dim) as u64
    }

    fn halves<'a, T: Real>(&self, params: &'a [T]) -> (MatRef<'a, T>, MatRef<'a, T>) {
        let (top, bottom) = params[self.weight.clone()].split_at(self.embed * self.out_dim);
        (
            MatRef::from_row_major_slice(top, self.embed, self.out_dim),
            MatRef::from_row_major_slice(bottom, self.embed, self.out_dim),
        )
    }

    /// `output [N, B, G] = ReLU((Â 1)[n] (s_b W_top) + (Â Xw W_bottom)[n])`.
    pub fn forward<T: Real>(
        &self,
        par: Par,
        params: &[T],
        graph: Graph<'_, T>,
        inputs: GraphInputs<'_, T>,
        scratch: GraphInputScratch<'_, T>,
        output: &mut [T],
    ) {
        let GraphInputScratch {
            score_proj,
            node_proj,
            node_term,
        } = scratch;
        self.forward_node_term(par, params, graph, inputs.node_embed, node_proj, node_term);
        self.forward_with_node_term(par, params, graph, inputs, score_proj, node_term, output);
    }

    /// The part of [`Self::forward`] that depends on the weights only, not on the batch:
    /// `node_proj = R [N, G] = Xw W_bottom` and `node_term = Q [N, G] = Â R`.
    pub fn forward_node_term<T: Real>(
        &self,
        par: Par,
        params: &[T],
        graph: Graph<'_, T>,
        node_embed: &[T],
        node_proj: &mut [T],
        node_term: &mut [T],
    ) {
        let (nodes, width) = (graph.nodes, self.out_dim);
        let (_, w_bottom) = self.halves(params);
        matmul(
            MatMut::from_row_major_slice_mut(node_proj, nodes, width),
            Accum::Replace,
            MatRef::from_row_major_slice(node_embed, nodes, self.embed),
            w_bottom,
            one::<T>(),
            par,
        );
        matmul(
            MatMut::from_row_major_slice_mut(node_term, nodes, width),
            Accum::Replace,
            graph.adj(),
            MatRef::from_row_major_slice(node_proj, nodes, width),
            one::<T>(),
            par,
        );
    }

    /// The rest of [`Self::forward`], given `node_term` from
    /// [`Self::forward_node_term`] with the same weights.
    #[allow(clippy::too_many_arguments)]
    pub fn forward_with_node_term<T: Real>(
        &self,
        par: Par,
        params: &[T],
        graph: Graph<'_, T>,
        inputs: GraphInputs<'_, T>,
        score_proj: &mut [T],
        node_term: &[T],
        output: &mut [T],
    ) {
        let (batch, nodes, width) = (inputs.batch, graph.nodes, self.out_dim);
        let (w_top, _) = self.halves(params);
        // P [B, G] = s [B, E] W_top
        matmul(
            MatMut::from_row_major_slice_mut(score_proj, batch, width),
            Accum::Replace,
            MatRef::from_row_major_slice(inputs.score_embed, batch, self.embed),
            w_top,
            one::<T>(),
            par,
        );
        // H1[n, b, :] = ReLU(a[n] P[b, :] + Q[n, :])
        for node in 0..nodes {
            let row_sum = graph.adj_row_sums[node];
            let node_row = &node_term[node * width..(node + 1) * width];
            for sample in 0..batch {
                let start = (node * batch + sample) * width;
                let out_row = &mut output[start..start + width];
                let score_row = &score_proj[sample * width..(sample + 1) * width];
                for ((out, &score), &node_value) in out_row.iter_mut().zip(score_row).zip(node_row)
                {
                    *out = (row_sum * score + node_value).relu();
                }
            }
        }
    }

    /// Backward of [`GraphInputConv::forward`], given its `inputs` and `output`.
    pub fn backward<T: Real>(
        &self,
        par: Par,
        params: &[T],
        graph: Graph<'_, T>,
        (inputs, output): (GraphInputs<'_, T>, &[T]),
        scratch: GraphInputScratch<'_, T>,
        buffers: GraphInputGrads<'_, T>,
    ) {
        let (batch, nodes, width) = (inputs.batch, graph.nodes, self.out_dim);
        let (w_top, w_bottom) = self.halves(params);
        let GraphInputScratch {
            score_proj: d_score_proj,
            node_proj: d_node_proj,
            node_term: d_node_term,
        } = scratch;
        let GraphInputGrads {
            d_output,
            grads,
            d_score_embed,
            d_node_embed,
        } = buffers;
        Activation::Relu.mask_in_place(d_output, output);
        // dP [1, B*G] = a^T [1, N] dZ [N, B*G]
        matmul(
            MatMut::from_row_major_slice_mut(d_score_proj, 1, batch * width),
            Accum::Replace,
            MatRef::from_row_major_slice(graph.adj_row_sums, 1, nodes),
            MatRef::from_row_major_slice(d_output, nodes, batch * width),
            one::<T>(),
            par,
        );
        // dQ [N, G] = sum over samples of dZ[n, b, :]
        d_node_term.fill(T::default());
        for node in 0..nodes {
            let total = &mut d_node_term[node * width..(node + 1) * width];
            for sample in 0..batch {
                let start = (node * batch + sample) * width;
                for (sum, &gradient) in total.iter_mut().zip(&d_output[start..start + width]) {
                    *sum += gradient;
                }
            }
        }
        // dR [N, G] = Â^T dQ
        matmul(
            MatMut::from_row_major_slice_mut(d_node_proj, nodes, width),
            Accum::Replace,
            graph.adj().transpose(),
            MatRef::from_row_major_slice(d_node_term, nodes, width),
            one::<T>(),
            par,
        );
        let d_score_proj = MatRef::from_row_major_slice(d_score_proj, batch, width);
        let d_node_proj = MatRef::from_row_major_slice(d_node_proj, nodes, width);
        let (d_top, d_bottom) = grads[self.weight.clone()].split_at_mut(self.embed * width);
        // dW_top += s^T dP; dW_bottom += Xw^T dR
        matmul(
            MatMut::from_row_major_slice_mut(d_top, self.embed, width),
            Accum::Add,
            MatRef::from_row_major_slice(inputs.score_embed, batch, self.embed).transpose(),
            d_score_proj,
            one::<T>(),
            par,
        );
        matmul(
            MatMut::from_row_major_slice_mut(d_bottom, self.embed, width),
            Accum::Add,
            MatRef::from_row_major_slice(inputs.node_embed, nodes, self.embed).transpose(),
            d_node_proj,
            one::<T>(),
            par,
        );
        // ds [B, E] = dP W_top^T; dXw [N, E] = dR W_bottom^T
        matmul(
            MatMut::from_row_major_slice_mut(d_score_embed, batch, self.embed),
            Accum::Replace,
            d_score_proj,
            w_top.transpose(),
            one::<T>(),
            par,
        );
        matmul(
            MatMut::from_row_major_slice_mut(d_node_embed, nodes, self.embed),
            Accum::Replace,
            d_node_proj,
            w_bottom.transpose(),
            one::<T>(),
            par,
        );
    }
}
