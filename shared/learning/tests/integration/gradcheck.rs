//! Central finite-difference checks of every hand-written backward pass, in `f64`.
//!
//! Each check builds a scalar loss `L = sum(c ⊙ outputs)` with fixed random
//! coefficients `c`, runs the analytic backward pass for dL/d(outputs) = c, and compares
//! every parameter (and input-gradient) entry with `(L(θ + h) - L(θ - h)) / 2h`.
//!
//! Tolerance: with h = 1e-5 in f64 the central difference has truncation error
//! O(h² |L'''|) ≈ 1e-10 and rounding error ≈ 1e-16 |L| / h ≈ 1e-11 at these sizes, so an
//! allowed error of 1e-6 + 1e-5 |g| sits four orders of magnitude above the numerical
//! noise and far below the O(|g|) error of any real bug (a wrong transpose, a missed
//! mask, a dropped term). Tiny dims (N = 5 nodes, E = 3, G = 4, H = 6) make checking
//! every entry cheap. ReLU kinks: parameters and inputs are continuous random values,
//! so a pre-activation lands within h of zero with probability ~1e-5 per unit.

use faer::{Accum, Par};
use learning::layers::{
    Activation, Dense, Graph, GraphConv, GraphConvGrads, GraphInputConv, GraphInputGrads,
    GraphInputScratch, GraphInputs, NodeMajor, RowMajor, RowMajorMut,
};
use learning::model::{
    AdjacencyProducts, Model, ModelConstants, ModelDims, ModelInputs, ModelKind, ModelOutputs,
    ModelSizes, Workspace,
};
use learning::params::{ParamInit, ParamLayout};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STEP: f64 = 1e-5;

fn random_vec(rng: &mut ChaCha8Rng, len: usize, scale: f64) -> Vec<f64> {
    (0..len)
        .map(|_| (rng.random::<f64>() * 2.0 - 1.0) * scale)
        .collect()
}

fn assert_close(what: &str, index: usize, numeric: f64, analytic: f64) {
    let allowed = 1e-6 + 1e-5 * numeric.abs().max(analytic.abs());
    assert!(
        (numeric - analytic).abs() <= allowed,
        "{what}[{index}]: finite difference {numeric:.10e} vs backward {analytic:.10e}"
    );
}

/// Compares `analytic` with central differences of `loss` around `point`, every entry.
fn check_all(what: &str, point: &[f64], analytic: &[f64], loss: impl Fn(&[f64]) -> f64) {
    assert_eq!(point.len(), analytic.len(), "{what}: gradient length");
    let mut probe = point.to_vec();
    for index in 0..point.len() {
        probe[index] = point[index] + STEP;
        let plus = loss(&probe);
        probe[index] = point[index] - STEP;
        let minus = loss(&probe);
        probe[index] = point[index];
        assert_close(what, index, (plus - minus) / (2.0 * STEP), analytic[index]);
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A connected, non-regular 5-node graph, Kipf-normalised: Â = D^-1/2 (A + I) D^-1/2.
fn kipf_adjacency(nodes: usize, edges: &[(usize, usize)]) -> Vec<f64> {
    let mut adj = vec![0.0; nodes * nodes];
    for node in 0..nodes {
        adj[node * nodes + node] = 1.0;
    }
    for &(a, b) in edges {
        adj[a * nodes + b] = 1.0;
        adj[b * nodes + a] = 1.0;
    }
    let degree: Vec<f64> = adj.chunks(nodes).map(|row| row.iter().sum()).collect();
    for a in 0..nodes {
        for b in 0..nodes {
            adj[a * nodes + b] /= (degree[a] * degree[b]).sqrt();
        }
    }
    adj
}

const EDGES: [(usize, usize); 5] = [(0, 1), (1, 2), (1, 3), (3, 4), (0, 4)];

fn dense_check(activation: Activation) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (batch, inputs, outputs) = (4, 5, 3);
    let mut layout = ParamLayout::new("test");
    let layer = Dense::declare(
        &mut layout,
        "fc",
        (inputs, outputs),
        activation,
        ParamInit::HeUniform,
    );
    let params = random_vec(&mut rng, layout.len(), 0.8);
    let input = random_vec(&mut rng, batch * inputs, 1.0);
    let coeffs = random_vec(&mut rng, batch * outputs, 1.0);
    let forward = |params: &[f64], input: &[f64]| {
        let mut output = vec![0.0; batch * outputs];
        layer.forward(
            Par::Seq,
            params,
            RowMajor::new(input, batch, inputs),
            RowMajorMut::new(&mut output, batch, outputs),
        );
        output
    };
    let output = forward(&params, &input);
    let mut d_output = coeffs.clone();
    let mut grads = vec![0.0; layout.len()];
    let mut d_input = vec![0.0; batch * inputs];
    layer.backward(
        Par::Seq,
        &params,
        (
            RowMajor::new(&input, batch, inputs),
            RowMajor::new(&output, batch, outputs),
        ),
        RowMajorMut::new(&mut d_output, batch, outputs),
        &mut grads,
        Some((
            RowMajorMut::new(&mut d_input, batch, inputs),
            Accum::Replace,
        )),
    );
    if activation == Activation::Relu {
        assert!(
            output.contains(&0.0) && output.iter().any(|v| *v > 0.0),
            "test should exercise both ReLU sides"
        );
    }
    check_all("dense params", &params, &grads, |p| {
        dot(&coeffs, &forward(p, &input))
    });
    check_all("dense input", &input, &d_input, |x| {
        dot(&coeffs, &forward(&params, x))
    });
}

#[test]
fn dense_relu_layer_matches_finite_differences() {
    dense_check(Activation::Relu);
}

#[test]
fn dense_identity_layer_as_used_by_the_heads_matches_finite_differences() {
    dense_check(Activation::Identity);
}

#[test]
fn dense_input_gradient_accumulates_with_accum_add() {
    let mut layout = ParamLayout::new("test");
    let layer = Dense::declare(
        &mut layout,
        "fc",
        (2, 2),
        Activation::Identity,
        ParamInit::HeUniform,
    );
    // W = [[1, 2], [3, 4]], b = 0
    let params = vec![1.0, 2.0, 3.0, 4.0, 0.0, 0.0];
    let input = vec![1.0, 1.0];
    let mut d_output = vec![1.0, 0.0];
    let mut grads = vec![0.0; 6];
    let mut d_input = vec![10.0, 20.0];
    layer.backward(
        Par::Seq,
        &params,
        (RowMajor::new(&input, 1, 2), RowMajor::new(&[], 0, 2)),
        RowMajorMut::new(&mut d_output, 1, 2),
        &mut grads,
        Some((RowMajorMut::new(&mut d_input, 1, 2), Accum::Add)),
    );
    // dX = dY W^T = [1, 3], added to [10, 20]
    assert_eq!(d_input, vec![11.0, 23.0]);
    assert_eq!(grads, vec![1.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
}

#[test]
fn graph_conv_layer_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (nodes, batch, inputs, outputs) = (5, 3, 4, 3);
    // Kipf's Â is symmetric; an asymmetric operator also checks that the backward pass
    // uses Â^T where it must.
    let asymmetric = random_vec(&mut rng, nodes * nodes, 0.5);
    for (adj, activation) in [
        (kipf_adjacency(nodes, &EDGES), Activation::Relu),
        (kipf_adjacency(nodes, &EDGES), Activation::Identity),
        (asymmetric, Activation::Relu),
    ] {
        let row_sums: Vec<f64> = adj.chunks(nodes).map(|row| row.iter().sum()).collect();
        let graph = Graph {
            adj_norm: &adj,
            adj_row_sums: &row_sums,
            nodes,
        };
        let mut layout = ParamLayout::new("test");
        let layer = GraphConv::declare(
            &mut layout,
            "gcn",
            (inputs, outputs),
            activation,
            ParamInit::HeUniform,
        );
        let params = random_vec(&mut rng, layout.len(), 0.8);
        let input = random_vec(&mut rng, nodes * batch * inputs, 1.0);
        let coeffs = random_vec(&mut rng, nodes * batch * outputs, 1.0);
        let forward = |params: &[f64], input: &[f64]| {
            let mut product = vec![0.0; nodes * batch * outputs];
            let mut output = vec![0.0; nodes * batch * outputs];
            layer.forward(
                Par::Seq,
                params,
                graph,
                NodeMajor {
                    data: input,
                    batch,
                    features: inputs,
                },
                &mut product,
                &mut output,
            );
            output
        };
        let output = forward(&params, &input);
        let mut d_output = coeffs.clone();
        let mut scratch = vec![0.0; nodes * batch * outputs];
        let mut grads = vec![0.0; layout.len()];
        let mut d_input = vec![0.0; nodes * batch * inputs];
        layer.backward(
            Par::Seq,
            &params,
            graph,
            (
                NodeMajor {
                    data: &input,
                    batch,
                    features: inputs,
                },
                &output,
            ),
            GraphConvGrads {
                d_output: &mut d_output,
                scratch: &mut scratch,
                grads: &mut grads,
                d_input: Some(&mut d_input),
            },
        );
        check_all("gcn params", &params, &grads, |p| {
            dot(&coeffs, &forward(p, &input))
        });
        check_all("gcn input", &input, &d_input, |x| {
            dot(&coeffs, &forward(&params, x))
        });
    }
}

#[test]
fn graph_input_layer_equals_a_plain_gcn_layer_on_the_concatenated_input_and_its_gradients_check() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let (nodes, batch, embed, hidden) = (5, 3, 3, 4);
    // Asymmetric on purpose: checks the Â^T in the backward pass (Kipf's Â is symmetric).
    let mut adj = kipf_adjacency(nodes, &EDGES);
    adj[1] += 0.3;
    adj[nodes * 3 + 2] -= 0.2;
    let row_sums: Vec<f64> = adj.chunks(nodes).map(|row| row.iter().sum()).collect();
    let graph = Graph {
        adj_norm: &adj,
        adj_row_sums: &row_sums,
        nodes,
    };
    let mut layout = ParamLayout::new("test");
    let layer = GraphInputConv::declare(&mut layout, "gcn1", embed, hidden);
    let params = random_vec(&mut rng, layout.len(), 0.8);
    let score_embed = random_vec(&mut rng, batch * embed, 1.0);
    let node_embed = random_vec(&mut rng, nodes * embed, 1.0);
    let coeffs = random_vec(&mut rng, nodes * batch * hidden, 1.0);
    let forward = |params: &[f64], score_embed: &[f64], node_embed: &[f64]| {
        let mut output = vec![0.0; nodes * batch * hidden];
        let (mut p, mut r, mut q) = (
            vec![0.0; batch * hidden],
            vec![0.0; nodes * hidden],
            vec![0.0; nodes * hidden],
        );
        layer.forward(
            Par::Seq,
            params,
            graph,
            GraphInputs {
                batch,
                score_embed,
                node_embed,
            },
            GraphInputScratch {
                score_proj: &mut p,
                node_proj: &mut r,
                node_term: &mut q,
            },
            &mut output,
        );
        output
    };
    let output = forward(&params, &score_embed, &node_embed);

    // The factorisation is exact: same result as ReLU(Â X W) with X[n, b] = [s_b, Xw_n].
    let mut plain_layout = ParamLayout::new("test");
    let plain = GraphConv::declare(
        &mut plain_layout,
        "gcn1",
        (2 * embed, hidden),
        Activation::Relu,
        ParamInit::HeUniform,
    );
    let mut concatenated = vec![0.0; nodes * batch * 2 * embed];
    for node in 0..nodes {
        for sample in 0..batch {
            let row = &mut concatenated[(node * batch + sample) * 2 * embed..][..2 * embed];
            row[..embed].copy_from_slice(&score_embed[sample * embed..][..embed]);
            row[embed..].copy_from_slice(&node_embed[node * embed..][..embed]);
        }
    }
    let mut product = vec![0.0; nodes * batch * hidden];
    let mut plain_output = vec![0.0; nodes * batch * hidden];
    plain.forward(
        Par::Seq,
        &params,
        graph,
        NodeMajor {
            data: &concatenated,
            batch,
            features: 2 * embed,
        },
        &mut product,
        &mut plain_output,
    );
    for (fast, slow) in output.iter().zip(&plain_output) {
        assert!(
            (fast - slow).abs() < 1e-12,
            "factorised {fast} vs plain {slow}"
        );
    }

    let mut d_output = coeffs.clone();
    let mut grads = vec![0.0; layout.len()];
    let mut d_score_embed = vec![0.0; batch * embed];
    let mut d_node_embed = vec![0.0; nodes * embed];
    let (mut p, mut r, mut q) = (
        vec![0.0; batch * hidden],
        vec![0.0; nodes * hidden],
        vec![0.0; nodes * hidden],
    );
    layer.backward(
        Par::Seq,
        &params,
        graph,
        (
            GraphInputs {
                batch,
                score_embed: &score_embed,
                node_embed: &node_embed,
            },
            &output,
        ),
        GraphInputScratch {
            score_proj: &mut p,
            node_proj: &mut r,
            node_term: &mut q,
        },
        GraphInputGrads {
            d_output: &mut d_output,
            grads: &mut grads,
            d_score_embed: &mut d_score_embed,
            d_node_embed: &mut d_node_embed,
        },
    );
    check_all("gcn1 params", &params, &grads, |w| {
        dot(&coeffs, &forward(w, &score_embed, &node_embed))
    });
    check_all("gcn1 score input", &score_embed, &d_score_embed, |s| {
        dot(&coeffs, &forward(&params, s, &node_embed))
    });
    check_all("gcn1 node input", &node_embed, &d_node_embed, |x| {
        dot(&coeffs, &forward(&params, &score_embed, x))
    });
}

struct TinyProblem {
    model: Model<f64>,
    /// The constants the model was built with (for relabelling the nodes).
    node_words: Vec<f64>,
    adj_norm: Vec<f64>,
    batch: usize,
    visual: Vec<f64>,
    scores: Vec<f64>,
    targets: Vec<u32>,
    logit_coeffs: Vec<f64>,
    value_coeffs: Vec<f64>,
}

/// The tiny graph's nodes and their detectors (4 detectors; nodes 1 and 4 have none).
const TINY_NODE_DETECTORS: [Option<usize>; 5] = [Some(0), None, Some(3), Some(1), None];

fn tiny_dims() -> ModelDims {
    ModelDims {
        visual_len: 7,
        scores_len: 4,
        word_dim: 3,
        num_nodes: 5,
        num_actions: 5,
    }
}

fn tiny_problem(kind: ModelKind, seed: u64) -> TinyProblem {
    tiny_problem_on(kind, seed, kipf_adjacency(tiny_dims().num_nodes, &EDGES))
}

/// [`tiny_problem`] with another normalised adjacency `[N, N]`.
fn tiny_problem_on(kind: ModelKind, seed: u64, adj_norm: Vec<f64>) -> TinyProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dims = tiny_dims();
    let sizes = ModelSizes {
        embed: 3,
        gcn_hidden: 4,
        joint_hidden: 6,
        node_hidden: 4,
    };
    let constants = ModelConstants {
        node_words: random_vec(&mut rng, dims.num_nodes * dims.word_dim, 1.0),
        adj_norm,
        node_detectors: TINY_NODE_DETECTORS.to_vec(),
    };
    let (node_words, adj_norm) = (constants.node_words.clone(), constants.adj_norm.clone());
    let model = Model::new(kind, dims, sizes, constants).unwrap();
    let batch = 3;
    TinyProblem {
        node_words,
        adj_norm,
        visual: random_vec(&mut rng, batch * dims.visual_len, 1.0),
        scores: (0..batch * dims.detections_len())
            .map(|_| rng.random::<f64>())
            .collect(),
        targets: vec![4, 1, 1],
        logit_coeffs: random_vec(&mut rng, batch * dims.num_actions, 1.0),
        value_coeffs: random_vec(&mut rng, batch, 1.0),
        model,
        batch,
    }
}

impl TinyProblem {
    fn inputs(&self) -> ModelInputs<'_, f64> {
        ModelInputs {
            batch: self.batch,
            visual: &self.visual,
            scores: &self.scores,
            targets: &self.targets,
        }
    }

    /// Logits and values of one forward pass of `inputs` through `workspace`.
    fn outputs(
        &self,
        params: &[f64],
        workspace: &mut Workspace<f64>,
        inputs: ModelInputs<'_, f64>,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut logits = vec![0.0; inputs.batch * self.model.dims().num_actions];
        let mut values = vec![0.0; inputs.batch];
        self.model
            .forward(
                params,
                workspace,
                inputs,
                ModelOutputs {
                    logits: &mut logits,
                    values: &mut values,
                },
            )
            .unwrap();
        (logits, values)
    }

    fn loss(&self, params: &[f64], workspace: &mut Workspace<f64>) -> f64 {
        let (logits, values) = self.outputs(params, workspace, self.inputs());
        dot(&self.logit_coeffs, &logits) + dot(&self.value_coeffs, &values)
    }

    /// Adds dL/dθ of the forward pass held in `workspace` into `grads`.
    fn backward_into(&self, params: &[f64], workspace: &mut Workspace<f64>, grads: &mut [f64]) {
        self.model
            .backward(
                params,
                workspace,
                self.inputs(),
                (&self.logit_coeffs, &self.value_coeffs),
                grads,
            )
            .unwrap();
    }

    fn analytic(&self, params: &[f64]) -> Vec<f64> {
        let mut workspace = Workspace::new();
        self.loss(params, &mut workspace);
        let mut grads = vec![0.0; params.len()];
        self.backward_into(params, &mut workspace, &mut grads);
        grads
    }
}

/// The parameters of `kind` whose gradient is identically zero by construction: the
/// semantic weights of a model not told the target (its word input is zeros).
fn zero_gradient_entries(kind: ModelKind) -> &'static [&'static str] {
    if kind.knows_target() {
        &[]
    } else {
        &["semantic.weight"]
    }
}

/// Every parameter entry's gradient against central finite differences, on a given
/// problem; the entries named in `zero_gradient` must have an identically zero
/// gradient, every other one a non-zero one.
fn whole_model_check_with(problem: TinyProblem, zero_gradient: &[&str]) {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    // Random values everywhere (biases too), so every bias gradient is exercised.
    let params = random_vec(&mut rng, problem.model.layout().len(), 0.7);
    let grads = problem.analytic(&params);
    let mut workspace = Workspace::new();
    for entry in problem.model.layout().entries() {
        let range = entry.range();
        let nonzero = grads[range.clone()].iter().any(|g| *g != 0.0);
        assert_eq!(
            nonzero,
            !zero_gradient.contains(&entry.name.as_str()),
            "{}: gradient identically zero: {}",
            entry.name,
            !nonzero
        );
        let mut probe = params.clone();
        for index in range {
            probe[index] = params[index] + STEP;
            let plus = problem.loss(&probe, &mut workspace);
            probe[index] = params[index] - STEP;
            let minus = problem.loss(&probe, &mut workspace);
            probe[index] = params[index];
            assert_close(
                &entry.name,
                index - entry.offset,
                (plus - minus) / (2.0 * STEP),
                grads[index],
            );
        }
    }
}

/// Every registered model, its branch included, on every parameter: a new model is
/// checked by being in [`ModelKind::ALL`].
#[test]
fn every_registered_model_matches_finite_differences_on_every_parameter() {
    for kind in ModelKind::ALL {
        whole_model_check_with(tiny_problem(kind, 21), zero_gradient_entries(kind));
    }
}

/// The tiny problem with its nodes relabelled by `order` (new node `i` is old node
/// `order[i]`): the graph, the word table, the detector map and the targets together.
fn permuted(problem: &TinyProblem, order: &[usize]) -> TinyProblem {
    let dims = *problem.model.dims();
    let nodes = dims.num_nodes;
    let rank: Vec<usize> = (0..nodes)
        .map(|old| order.iter().position(|&o| o == old).unwrap())
        .collect();
    let words = problem.node_words.clone();
    let node_words = order
        .iter()
        .flat_map(|&old| words[old * dims.word_dim..(old + 1) * dims.word_dim].to_vec())
        .collect();
    let adj = &problem.adj_norm;
    let adj_norm = (0..nodes * nodes)
        .map(|i| adj[order[i / nodes] * nodes + order[i % nodes]])
        .collect();
    let node_detectors = order.iter().map(|&old| TINY_NODE_DETECTORS[old]).collect();
    let model = Model::new(
        problem.model.kind(),
        dims,
        *problem.model.sizes(),
        ModelConstants {
            node_words,
            adj_norm,
            node_detectors,
        },
    )
    .unwrap();
    TinyProblem {
        model,
        targets: problem
            .targets
            .iter()
            .map(|&t| rank[t as usize] as u32)
            .collect(),
        visual: problem.visual.clone(),
        scores: problem.scores.clone(),
        logit_coeffs: problem.logit_coeffs.clone(),
        value_coeffs: problem.value_coeffs.clone(),
        node_words: problem.node_words.clone(),
        adj_norm: problem.adj_norm.clone(),
        batch: problem.batch,
    }
}

/// The kinds that read the knowledge graph, so that the products with Â apply.
fn graph_kinds() -> impl Iterator<Item = ModelKind> {
    ModelKind::ALL.into_iter().filter(|kind| kind.uses_graph())
}

#[test]
fn every_graph_model_checks_with_sparse_adjacency_products_too() {
    // The tiny graph's Â is too dense for the default to take the sparse path (a
    // 53-node mined graph's is not; next test), so it is forced here.
    for kind in graph_kinds() {
        let mut problem = tiny_problem(kind, 21);
        assert!(
            !problem.model.sparse_adjacency(),
            "{kind:?}: the tiny Â is dense"
        );
        problem
            .model
            .set_adjacency_products(AdjacencyProducts::Sparse);
        assert!(problem.model.sparse_adjacency());
        whole_model_check_with(problem, zero_gradient_entries(kind));
    }
}

#[test]
fn sparse_and_dense_adjacency_products_give_the_same_outputs_and_gradients() {
    // Kipf's Â is symmetric; an asymmetric one (some entries zero) also tells Â from
    // Âᵀ in the backward pass.
    let mut rng = ChaCha8Rng::seed_from_u64(30);
    let nodes = tiny_dims().num_nodes;
    let asymmetric: Vec<f64> = (0..nodes * nodes)
        .map(|i| if i % 3 == 1 { 0.0 } else { rng.random::<f64>() })
        .collect();
    let problems = graph_kinds().flat_map(|kind| {
        [
            tiny_problem(kind, 31),
            tiny_problem_on(kind, 31, asymmetric.clone()),
        ]
    });
    for mut problem in problems {
        let kind = problem.model.kind();
        let mut rng = ChaCha8Rng::seed_from_u64(32);
        let params = random_vec(&mut rng, problem.model.layout().len(), 0.7);
        let mut results = Vec::new();
        for products in [AdjacencyProducts::Dense, AdjacencyProducts::Sparse] {
            problem.model.set_adjacency_products(products);
            let mut workspace = Workspace::new();
            let outputs = problem.outputs(&params, &mut workspace, problem.inputs());
            let mut grads = vec![0.0; params.len()];
            problem.backward_into(&params, &mut workspace, &mut grads);
            results.push((outputs, grads));
        }
        let ((dense_out, dense_grads), (sparse_out, sparse_grads)) = (&results[0], &results[1]);
        let pairs = dense_out
            .0
            .iter()
            .chain(&dense_out.1)
            .chain(dense_grads)
            .zip(sparse_out.0.iter().chain(&sparse_out.1).chain(sparse_grads));
        let mut compared = 0;
        for (index, (dense, sparse)) in pairs.enumerate() {
            assert!(
                (dense - sparse).abs() <= 1e-12 * (1.0 + dense.abs()),
                "{kind:?} entry {index}: dense {dense} sparse {sparse}"
            );
            compared += 1;
        }
        assert!(
            compared > params.len(),
            "outputs and every gradient compared"
        );
        assert!(dense_grads.iter().any(|g| *g != 0.0));
    }
}

#[test]
fn the_default_adjacency_products_are_sparse_for_a_mined_sized_graph_and_dense_for_a_full_one() {
    let dims = ModelDims {
        visual_len: 7,
        scores_len: 4,
        word_dim: 3,
        num_nodes: 53,
        num_actions: 5,
    };
    let sizes = ModelSizes {
        embed: 3,
        gcn_hidden: 4,
        joint_hidden: 6,
        node_hidden: 4,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    // 71 edges like the mined kitchen graph: a ring plus chords.
    let sparse_edges: Vec<(usize, usize)> = (0..53)
        .map(|i| (i, (i + 1) % 53))
        .chain((0..18).map(|i| (i, i + 20)))
        .collect();
    let full_edges: Vec<(usize, usize)> = (0..53)
        .flat_map(|i| (i + 1..53).map(move |j| (i, j)))
        .collect();
    for (edges, sparse) in [(sparse_edges, true), (full_edges, false)] {
        let constants = ModelConstants {
            node_words: random_vec(&mut rng, 53 * 3, 1.0),
            adj_norm: kipf_adjacency(53, &edges),
            node_detectors: (0..53).map(|n| (n < 4).then_some(n)).collect(),
        };
        let mut model = Model::new(ModelKind::TcGcnSelf, dims, sizes, constants).unwrap();
        assert_eq!(model.sparse_adjacency(), sparse, "{} edges", edges.len());
        model.set_adjacency_products(AdjacencyProducts::Dense);
        assert!(!model.sparse_adjacency());
        model.set_adjacency_products(AdjacencyProducts::Auto);
        assert_eq!(model.sparse_adjacency(), sparse);
    }
}

/// Random parameters for `problem`'s model, every entry (weights and biases alike)
/// uniform in `[-0.7, 0.7]`, with the check that no bias is zero: initial parameters
/// have zero biases, which would hide a bias that belongs to a node index.
fn random_params_with_biases(problem: &TinyProblem, seed: u64) -> Vec<f64> {
    let layout = problem.model.layout();
    let params = random_vec(&mut ChaCha8Rng::seed_from_u64(seed), layout.len(), 0.7);
    let biases: Vec<_> = layout
        .entries()
        .iter()
        .filter(|e| e.name.ends_with(".bias"))
        .collect();
    assert!(!biases.is_empty(), "the layout has biases");
    for entry in biases {
        assert!(
            params[entry.range()].iter().all(|v| *v != 0.0),
            "{} has a zero entry",
            entry.name
        );
    }
    params
}

/// Relabelling the nodes leaves the outputs of every model the registry calls
/// node-order-free unchanged ([`ModelKind::node_order_free`]), and changes those of
/// every other one, so the check can tell the two apart.
#[test]
fn permuting_the_nodes_leaves_exactly_the_node_order_free_models_unchanged() {
    const ORDERS: [[usize; 5]; 3] = [[4, 3, 2, 1, 0], [2, 0, 4, 1, 3], [1, 2, 3, 4, 0]];
    for kind in ModelKind::ALL {
        // Random parameters, biases included, several draws: with the initial
        // parameters (zero biases) a bias per node index would go unseen.
        for param_seed in [7, 8, 9] {
            let problem = tiny_problem(kind, 51);
            let params = random_params_with_biases(&problem, param_seed);
            let (logits, values) =
                problem.outputs(&params, &mut Workspace::new(), problem.inputs());
            if kind.uses_scores() {
                // The scores are alive with these parameters: the readings of
                // detector 3 (node 2's) move the output. An unchanged output under
                // relabelling then means something.
                let dims = *problem.model.dims();
                let mut scores = problem.scores.clone();
                for sample in 0..problem.batch {
                    for field in 0..4 {
                        scores[sample * dims.detections_len() + field * dims.scores_len + 3] += 0.3;
                    }
                }
                let moved = problem.outputs(
                    &params,
                    &mut Workspace::new(),
                    ModelInputs {
                        scores: &scores,
                        ..problem.inputs()
                    },
                );
                assert_ne!(
                    (logits.clone(), values.clone()),
                    moved,
                    "{kind}, parameters {param_seed}: the scores are unread"
                );
            }
            let mut largest_change: f64 = 0.0;
            for order in ORDERS {
                let other = permuted(&problem, &order);
                let (p_logits, p_values) =
                    other.outputs(&params, &mut Workspace::new(), other.inputs());
                for (a, b) in logits
                    .iter()
                    .chain(&values)
                    .zip(p_logits.iter().chain(&p_values))
                {
                    largest_change = largest_change.max((a - b).abs() / a.abs().max(1.0));
                }
            }
            if kind.node_order_free() {
                assert!(
                    largest_change <= 1e-12,
                    "{kind}, parameters {param_seed}: relabelling moved an output by {largest_change}"
                );
            } else {
                assert!(
                    largest_change > 1e-9,
                    "{kind}, parameters {param_seed}: relabelling changed nothing"
                );
            }
        }
    }
}

#[test]
fn tc_gcn_reads_the_target_through_its_node_and_the_evidence_through_its_detector() {
    let problem = tiny_problem(ModelKind::TcGcn, 53);
    // Random values everywhere, so that no ReLU layer of the tiny widths is dead.
    let params = random_vec(
        &mut ChaCha8Rng::seed_from_u64(9),
        problem.model.layout().len(),
        0.7,
    );
    let base = problem.outputs(&params, &mut Workspace::new(), problem.inputs());
    // Another target changes the output (the flag moves).
    let targets = [2, 1, 1];
    let moved = problem.outputs(
        &params,
        &mut Workspace::new(),
        ModelInputs {
            targets: &targets,
            ..problem.inputs()
        },
    );
    assert_ne!(base, moved);
    // Detector 2 belongs to no node: with the semantic and score-free trunk it is read
    // by nobody, so changing its readings (score, bearing, distance) changes nothing.
    let dims = *problem.model.dims();
    let c = dims.scores_len;
    let mut scores = problem.scores.clone();
    for sample in 0..problem.batch {
        for field in 0..4 {
            scores[sample * dims.detections_len() + field * c + 2] += 0.3;
        }
    }
    let unread = problem.outputs(
        &params,
        &mut Workspace::new(),
        ModelInputs {
            scores: &scores,
            ..problem.inputs()
        },
    );
    assert_eq!(base, unread);
    // Detector 3 is node 2's: its bearing alone changes the output (of sample 1: with
    // these parameters every ReLU unit of sample 0's readout happens to be off).
    let mut scores = problem.scores.clone();
    scores[dims.detections_len() + c + 3] += 0.3;
    let bearing = problem.outputs(
        &params,
        &mut Workspace::new(),
        ModelInputs {
            scores: &scores,
            ..problem.inputs()
        },
    );
    assert_ne!(base, bearing);
}

/// The defect TC-GCN-self removes. Nodes 0 and 1 are linked only to each other and
/// share a word vector, so their rows of Â are equal; node 0 has a detector, node 1
/// none. Through Â alone (TC-GCN) every layer averages the two nodes' features, so the
/// policy is the same whether the target is node 0, whose detector reads a score, or
/// node 1, which only stands next to it: a novel target's node cannot tell its own
/// evidence from its anchor's. The self path keeps them apart.
#[test]
fn only_the_self_path_tells_a_targets_own_evidence_from_its_neighbours() {
    let outputs_for = |kind: ModelKind, target: u32| {
        let problem = tiny_problem(kind, 61);
        let dims = *problem.model.dims();
        let mut node_words = problem.node_words.clone();
        let word = node_words[..dims.word_dim].to_vec();
        node_words[dims.word_dim..2 * dims.word_dim].copy_from_slice(&word);
        let mut detectors = TINY_NODE_DETECTORS.to_vec();
        detectors[1] = None;
        let model = Model::new(
            kind,
            dims,
            *problem.model.sizes(),
            ModelConstants {
                node_words,
                adj_norm: kipf_adjacency(dims.num_nodes, &[(0, 1), (2, 3), (3, 4)]),
                node_detectors: detectors,
            },
        )
        .unwrap();
        let params = random_vec(
            &mut ChaCha8Rng::seed_from_u64(17),
            model.layout().len(),
            0.7,
        );
        let problem = TinyProblem {
            model,
            targets: vec![target; problem.batch],
            ..problem
        };
        problem.outputs(&params, &mut Workspace::new(), problem.inputs())
    };
    let same = |a: &(Vec<f64>, Vec<f64>), b: &(Vec<f64>, Vec<f64>)| {
        a.0.iter()
            .chain(&a.1)
            .zip(b.0.iter().chain(&b.1))
            .all(|(x, y)| (x - y).abs() <= 1e-12 * x.abs().max(1.0))
    };
    let mixed = (
        outputs_for(ModelKind::TcGcn, 0),
        outputs_for(ModelKind::TcGcn, 1),
    );
    assert!(same(&mixed.0, &mixed.1), "TC-GCN averages the pair");
    let kept = (
        outputs_for(ModelKind::TcGcnSelf, 0),
        outputs_for(ModelKind::TcGcnSelf, 1),
    );
    assert!(!same(&kept.0, &kept.1), "TC-GCN-self tells them apart");
}

/// A weights generation is a promise about the weights only: whatever a TC-GCN keeps
/// under it must not carry one batch's targets or observations (visual features,
/// detector readings) into the next. Each pass through one promised workspace, and
/// the backward pass after it, equals a fresh workspace's.
#[test]
fn a_weights_generation_cannot_carry_one_batchs_targets_or_observations_into_the_next_pass() {
    for kind in ModelKind::ALL {
        let problem = tiny_problem(kind, 57);
        let params = random_params_with_biases(&problem, 13);
        let dims = *problem.model.dims();
        let mut rng = ChaCha8Rng::seed_from_u64(58);
        let mut other_observations = || {
            let visual = random_vec(&mut rng, problem.batch * dims.visual_len, 1.0);
            let scores: Vec<f64> = (0..problem.batch * dims.detections_len())
                .map(|_| rng.random::<f64>())
                .collect();
            (visual, scores)
        };
        // (targets, visual, scores): the targets alone, the visual features alone, the
        // detector readings alone, then all three, then back to the first batch.
        let (visual_b, _) = other_observations();
        let (_, scores_c) = other_observations();
        let (visual_d, scores_d) = other_observations();
        let batches: Vec<([u32; 3], Vec<f64>, Vec<f64>)> = vec![
            ([4, 1, 1], problem.visual.clone(), problem.scores.clone()),
            ([0, 2, 3], problem.visual.clone(), problem.scores.clone()),
            ([0, 2, 3], visual_b.clone(), problem.scores.clone()),
            ([0, 2, 3], visual_b, scores_c),
            ([3, 3, 0], visual_d, scores_d),
            ([4, 1, 1], problem.visual.clone(), problem.scores.clone()),
        ];
        let mut promised = Workspace::new();
        promised.set_weights_generation(Some(1));
        let mut previous: Option<(Vec<f64>, Vec<f64>)> = None;
        for (step, (targets, visual, scores)) in batches.iter().enumerate() {
            // Whether this batch differs from the previous one in an input the kind reads.
            let read_change = step > 0 && {
                let (last_targets, last_visual, last_scores) = &batches[step - 1];
                (kind.knows_target() && last_targets != targets)
                    || last_visual != visual
                    || (kind.uses_scores() && last_scores != scores)
            };
            let inputs = ModelInputs {
                batch: problem.batch,
                visual,
                scores,
                targets,
            };
            let fresh = problem.outputs(&params, &mut Workspace::new(), inputs);
            // Every change of a read input changes the output, so a stale value would
            // show.
            if let Some(previous) = previous.as_ref().filter(|_| read_change) {
                assert_ne!(
                    *previous, fresh,
                    "{kind}, batch {step}: the input is unread"
                );
            }
            assert_eq!(
                problem.outputs(&params, &mut promised, inputs),
                fresh,
                "{kind}, batch {step}"
            );
            // The gradient of the promised pass is the fresh pass's too.
            let backward = |workspace: &mut Workspace<f64>| {
                let mut grads = vec![0.0; params.len()];
                problem
                    .model
                    .backward(
                        &params,
                        workspace,
                        inputs,
                        (&problem.logit_coeffs, &problem.value_coeffs),
                        &mut grads,
                    )
                    .unwrap();
                grads
            };
            if step % 2 == 1 {
                let mut fresh_workspace = Workspace::new();
                problem.outputs(&params, &mut fresh_workspace, inputs);
                assert_eq!(
                    backward(&mut promised),
                    backward(&mut fresh_workspace),
                    "{kind}, batch {step}: gradients"
                );
            }
            previous = Some(fresh);
        }
    }
}

#[test]
fn a3c_blind_ignores_the_target() {
    // Its gradients are checked with every model's; the word input is zeros, so the
    // semantic weights get no gradient there, only its bias.
    let problem = tiny_problem(ModelKind::A3cBlind, 41);
    let params = problem.model.initial_params(3);
    let outputs = |targets: &[u32]| {
        let inputs = ModelInputs {
            targets,
            ..problem.inputs()
        };
        problem.outputs(&params, &mut Workspace::new(), inputs)
    };
    assert_eq!(outputs(&[4, 1, 1]), outputs(&[0, 2, 3]));
    // The A3C baseline does depend on the target.
    let seeing = tiny_problem(ModelKind::A3c, 41);
    let a = seeing.loss(&params_of(&seeing, 3), &mut Workspace::new());
    let mut other = tiny_problem(ModelKind::A3c, 41);
    other.targets = vec![0, 2, 3];
    let b = other.loss(&params_of(&other, 3), &mut Workspace::new());
    assert_ne!(a, b);
}

fn params_of(problem: &TinyProblem, seed: u64) -> Vec<f64> {
    problem.model.initial_params(seed)
}

#[test]
fn backward_accumulates_into_the_gradient_buffer() {
    for kind in ModelKind::ALL {
        let problem = tiny_problem(kind, 31);
        let params = problem.model.initial_params(5);
        let once = problem.analytic(&params);
        let mut workspace = Workspace::new();
        problem.loss(&params, &mut workspace);
        let mut twice = once.clone();
        problem.backward_into(&params, &mut workspace, &mut twice);
        for (a, b) in once.iter().zip(&twice) {
            assert!((2.0 * a - b).abs() <= 1e-12 * a.abs().max(1.0), "{kind}");
        }
    }
}

#[test]
fn model_kinds_are_named_by_their_slugs_in_config_files() {
    for kind in ModelKind::ALL {
        let json = serde_json::to_string(&kind).unwrap();
        assert_eq!(json, format!("\"{}\"", kind.slug()));
        assert_eq!(serde_json::from_str::<ModelKind>(&json).unwrap(), kind);
        assert_eq!(ModelKind::parse(kind.slug()), Some(kind));
    }
}

/// Under one weights generation every model gives a fresh pass's outputs and
/// gradients; the models that say they reuse weights work
/// ([`Model::reuses_weights_work`]) really do (a broken promise shows), the others
/// recompute everything in every call; a new generation or none recomputes.
#[test]
fn a_weights_generation_gives_the_same_outputs_and_gradients_and_reuses_what_the_model_says() {
    for kind in ModelKind::ALL {
        let problem = tiny_problem(kind, 41);
        let mut params = random_params_with_biases(&problem, 9);
        let fresh = |params: &[f64], inputs| problem.outputs(params, &mut Workspace::new(), inputs);
        let other_visual: Vec<f64> = problem.visual.iter().map(|v| 1.0 - v).collect();
        let other_scores: Vec<f64> = problem.scores.iter().map(|s| 1.0 - s).collect();
        let other_inputs = ModelInputs {
            visual: &other_visual,
            scores: &other_scores,
            ..problem.inputs()
        };

        let mut reused = Workspace::new();
        reused.set_weights_generation(Some(1));
        // Two calls of one generation with different observations: exactly a fresh pass.
        assert_eq!(
            problem.outputs(&params, &mut reused, problem.inputs()),
            fresh(&params, problem.inputs()),
            "{kind}"
        );
        assert_eq!(
            problem.outputs(&params, &mut reused, other_inputs),
            fresh(&params, other_inputs),
            "{kind}"
        );
        // And its backward equals the fresh one's.
        let mut grads = vec![0.0; params.len()];
        problem.outputs(&params, &mut reused, problem.inputs());
        problem.backward_into(&params, &mut reused, &mut grads);
        assert_eq!(grads, problem.analytic(&params), "{kind}");

        // Weights changed in place under the same generation (a broken promise): a
        // model that reuses weights work still acts with the old, one that does not
        // acts with the new.
        problem.outputs(&params, &mut reused, problem.inputs());
        for value in params.iter_mut() {
            *value *= 1.5;
        }
        let after_broken_promise = problem.outputs(&params, &mut reused, problem.inputs());
        assert_eq!(
            after_broken_promise != fresh(&params, problem.inputs()),
            problem.model.reuses_weights_work(),
            "{kind}: stale outputs after a broken promise"
        );
        // A new generation recomputes.
        reused.set_weights_generation(Some(2));
        assert_eq!(
            problem.outputs(&params, &mut reused, problem.inputs()),
            fresh(&params, problem.inputs()),
            "{kind}"
        );
        // No promise: every call recomputes, as an update loop needs.
        reused.set_weights_generation(None);
        for value in params.iter_mut() {
            *value *= 0.5;
        }
        assert_eq!(
            problem.outputs(&params, &mut reused, problem.inputs()),
            fresh(&params, problem.inputs()),
            "{kind}"
        );
    }
}

#[test]
fn a_backward_pass_invalidates_the_reused_weights_work() {
    for kind in ModelKind::ALL {
        let problem = tiny_problem(kind, 43);
        let params = problem.model.initial_params(11);
        let mut workspace = Workspace::new();
        workspace.set_weights_generation(Some(5));
        let before = problem.outputs(&params, &mut workspace, problem.inputs());
        let mut grads = vec![0.0; params.len()];
        problem.backward_into(&params, &mut workspace, &mut grads);
        // The backward may write gradients into the reused buffers; the same
        // generation must not act with them.
        assert_eq!(
            problem.outputs(&params, &mut workspace, problem.inputs()),
            before,
            "{kind}"
        );
    }
}
